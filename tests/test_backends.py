"""The backends: units in dependency order, failures named, resumable evaluations, Ray results equal to local ones."""

import json
import os
import shutil

import pytest
import torch
from test_pipeline import TINY_GRID
from test_reproduce import _write, _write_task_table

from torchrl_fusion.backends import LocalBackend, RayBackend, UnitFailed, WorkUnit, make_backend
from torchrl_fusion.pipeline import evaluate, load_config, run_pipeline
from torchrl_fusion.pipeline.config import ConfigError
from torchrl_fusion.pipeline.evaluation import EvaluationPlan, run_plans
from torchrl_fusion.reproduction import reproduce
from torchrl_fusion.testing import die_once, raise_value_error

# Under pytest-xdist: the module-scoped tiny run and Ray instance, built once on one worker.
pytestmark = pytest.mark.xdist_group("backends")

try:
    import ray
except ImportError:  # the ray extra is missing: CI installs it (the test extra), so only a partial checkout skips
    if os.environ.get("CI"):
        raise
    ray = None


def test_local_backend_runs_in_order_and_names_the_failing_unit():
    units = [WorkUnit("a", pow, (2, 3)), WorkUnit("b", pow, (3, 2), after=["a"])]
    assert [(unit.key, result) for unit, result in LocalBackend().run(units)] == [("a", 8), ("b", 9)]
    with pytest.raises(UnitFailed, match="boom failed: ValueError: no good") as info:
        list(LocalBackend().run([WorkUnit("boom", raise_value_error, ("no good",))]))
    assert isinstance(info.value.__cause__, ValueError)


@pytest.mark.parametrize(
    "units, message",
    [
        ([WorkUnit("a", pow, (1, 1)), WorkUnit("a", pow, (1, 1))], "two units are named 'a'"),
        ([WorkUnit("b", pow, (1, 1), after=["a"]), WorkUnit("a", pow, (1, 1))], "waits for \\['a'\\]"),
    ],
)
def test_a_batch_out_of_dependency_order_is_refused(units, message):
    with pytest.raises(ValueError, match=message):
        list(LocalBackend().run(units))


def test_backend_config_is_checked():
    with pytest.raises(ConfigError, match="backend.name = 'dask'"):
        load_config("quickstart", ["backend.name=dask"])
    with pytest.raises(ConfigError, match="backend.num_cpus must be > 0"):
        load_config("quickstart", ["backend.name=ray", "backend.num_cpus=0"])
    with pytest.raises(ValueError, match="choose local or ray"):
        make_backend({"name": "dask"})
    assert isinstance(make_backend(load_config("quickstart")["backend"]), LocalBackend)


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """A trained tiny grid run (task, intent, MORL) and its local evaluation."""
    root = tmp_path_factory.mktemp("backends")
    config = load_config("quickstart", [f"run.dir={root / 'local'}", *TINY_GRID])
    run_pipeline(config, log=lambda *_: None)
    return root, config, json.loads((root / "local" / "evaluation" / "results.json").read_text())


def _evaluation_of(root, name: str, overrides=()) -> dict:
    return load_config(
        "quickstart", [f"run.dir={root / name}", f"run.inherit=[{root / 'local'}]", *TINY_GRID, *overrides]
    )


def _same_evaluation(a: dict, b: dict) -> bool:
    return all(a[key] == b[key] for key in ("results", "per_seed", "traces", "spreads", "fusion", "seeds"))


@pytest.mark.slow
def test_an_interrupted_evaluation_resumes_from_its_finished_units(tiny_run):
    """Units finished before a crash are read back, not run again; the results are those of one uninterrupted run."""
    root, _, local = tiny_run
    config = _evaluation_of(root, "resumed")
    plan = EvaluationPlan(config)
    units = plan.units()
    assert len(units) == len(config["evaluate"]["methods"]) * config["evaluate"]["seeds"]
    for unit, result in LocalBackend().run(units[:3]):  # then the process dies
        plan.record(unit, result)
    again = EvaluationPlan(config)
    assert [unit.key for unit in again.units()] == [unit.key for unit in units[3:]]
    (root / "resumed" / "evaluation" / "units" / f"{units[3].args[1]}_seed{100 + units[3].args[2]}.json").write_text(
        "{torn"
    )  # a torn journal entry is run again
    assert len(EvaluationPlan(config).units()) == len(units) - 3
    # A finished entry whose metric turned NaN (or lost its result) is not trusted: that unit runs again.
    finished = root / "resumed" / "evaluation" / "units" / f"{units[0].args[1]}_seed{100 + units[0].args[2]}.json"
    kept = finished.read_text()
    entry = json.loads(kept)
    for damaged in (
        {**entry, "result": {**entry["result"], "metrics": {k: float("nan") for k in entry["result"]["metrics"]}}},
        {"inputs": entry["inputs"]},
    ):
        finished.write_text(json.dumps(damaged))
        assert units[0].key in [unit.key for unit in EvaluationPlan(config).units()]
    finished.write_text(kept)
    run_plans([again])
    assert _same_evaluation(json.loads((root / "resumed" / "evaluation" / "results.json").read_text()), local)
    assert not (root / "resumed" / "evaluation" / "units").exists()  # results.json holds it all
    # A unit's result is reused only under the inputs its episodes depend on: other fusion settings run the fused
    # methods again, a retrained intent model RUDDER too, while DQN and MORL act on their own networks.
    plan = EvaluationPlan(config)
    for unit, result in LocalBackend().run(plan.units()):
        plan.record(unit, result)
    fusing = [unit.key for unit in units if unit.args[1] in ("static", "dynamic")]
    new_fusion = EvaluationPlan(_evaluation_of(root, "resumed", ["fusion.t_max=0.9"]))
    assert [unit.key for unit in new_fusion.units()] == fusing
    intent = root / "resumed" / "checkpoints" / "intent.pt"
    intent.parent.mkdir(exist_ok=True)
    shutil.copy(root / "local" / "checkpoints" / "intent.pt", intent)  # as if retrained: other bytes, same inputs
    with open(intent, "ab") as f:
        f.write(b"\0")
    rerun = [unit.args[1] for unit in EvaluationPlan(config).units()]
    assert set(rerun) == {"rudder", "static", "dynamic"} and len(rerun) == len(units) - 2 * config["evaluate"]["seeds"]


@pytest.fixture(scope="module")
def ray_backend():
    if ray is None:
        pytest.skip("ray is not installed (pip install '.[ray]')")
    backend = RayBackend(num_cpus=2, log_every=5.0)
    yield backend
    ray.shutdown()


@pytest.mark.slow
def test_ray_evaluation_equals_the_local_one(tiny_run, ray_backend):
    root, _, local = tiny_run
    evaluate(_evaluation_of(root, "ray"), ray_backend)
    assert _same_evaluation(json.loads((root / "ray" / "evaluation" / "results.json").read_text()), local)


def test_ray_retries_a_unit_whose_worker_died_and_returns_it_once(tmp_path, ray_backend):
    marker = tmp_path / "tries"
    units = [WorkUnit("first", pow, (2, 5)), WorkUnit("dies once", die_once, (str(marker), 42), after=["first"])]
    assert sorted((unit.key, result) for unit, result in ray_backend.run(units)) == [("dies once", 42), ("first", 32)]
    assert len(marker.read_text().split()) == 2  # killed once, then run again
    with pytest.raises(UnitFailed, match="bad failed on Ray: ValueError: no good"):
        list(ray_backend.run([WorkUnit("bad", raise_value_error, ("no good",))]))
    with pytest.raises(ValueError, match="'wide' needs 3 CPUs but the Ray cluster has 2"):
        list(ray_backend.run([WorkUnit("wide", pow, (2, 2), num_cpus=3)]))
    no_retries = RayBackend(num_cpus=2, max_retries=0)
    with pytest.raises(UnitFailed, match="dies failed on Ray"):
        list(no_retries.run([WorkUnit("dies", die_once, (str(tmp_path / "other"), 1))]))


def _weights(checkpoint) -> dict:
    state = torch.load(checkpoint, weights_only=True)["state"]
    return state["model"] if "model" in state else state["actor"]


@pytest.mark.slow
def test_reproduce_on_ray_trains_and_evaluates_as_the_local_backend(tmp_path, monkeypatch, ray_backend):
    """A task folder and a table inheriting it, reproduced from scratch on each backend: the same checkpoints (bit
    for bit) and the same tables."""
    tables = {}
    for name, backend in (("local", LocalBackend()), ("ray", ray_backend)):
        work = tmp_path / name
        work.mkdir()
        monkeypatch.chdir(work)
        results = work / "res"
        _write_task_table(results, ["task_run", "table"])
        _write(
            results / "table" / "reproduce.yaml",
            {"title": "A tiny table", "runs": [{"name": "preference", "train": ["intent", "morl"]}]},
        )
        _write(
            results / "table" / "preference.yaml",
            {
                "defaults": ["/task_run/task@_here_", "_self_"],
                "run": {"dir": "res/table/preference", "inherit": ["res/task_run/task"]},
            },
        )
        tables[name] = reproduce(train=True, results_dir=results, backend=backend, log=lambda *_: None)
        timings = json.loads((results / "table" / "preference" / "timings.json").read_text())
        assert timings.keys() == {"intent", "morl"}
    assert tables["ray"] == tables["local"]
    for stage, path in (("task", "task_run/task"), ("intent", "table/preference"), ("morl", "table/preference")):
        a, b = (_weights(tmp_path / n / "res" / path / "checkpoints" / f"{stage}.pt") for n in tables)
        assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a), stage
    readme = {n: (tmp_path / n / "res" / "table" / "README.md").read_text().split("evaluation ")[0] for n in tables}
    assert readme["ray"] == readme["local"]
