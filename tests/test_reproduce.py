"""The reproduction driver: shared checkpoints through run.inherit, the paper's criteria, the target, regeneration."""

import json
from pathlib import Path

import pytest
import torch
import yaml
from test_pipeline import TINY_GRID

from torchrl_fusion.pipeline import load_config
from torchrl_fusion.pipeline.run import RunDirectory
from torchrl_fusion.pipeline.verdicts import target_verdict
from torchrl_fusion.reproduction import paper_criteria, reproduce

HIGHWAY = load_config("config", ["env=highway"])
HIGHWAY_AVOIDANCE = load_config("config", ["env=highway", "intent.mode=avoidance"])
GRID = load_config("config")
GRID_AVOIDANCE = load_config("config", ["intent.mode=avoidance"])


def _stats(**values):
    return {k: {"mean": v, "std": 0.0} for k, v in values.items()}


def _sample(**methods):
    """A ``results.json``-like dict from per-seed values: ``method={metric: [one value per seed]}``."""
    per_seed = {m: [dict(zip(v, row)) for row in zip(*v.values())] for m, v in methods.items()}
    results = {m: {k: {"mean": sum(x) / len(x), "std": 0.0} for k, x in v.items()} for m, v in methods.items()}
    return {"results": results, "per_seed": per_seed}


def test_inherit_reads_inherited_checkpoints_and_prefers_its_own(tmp_path):
    parent = load_config("quickstart", [f"run.dir={tmp_path / 'parent'}"])
    RunDirectory(parent).save_checkpoint("intent", {"who": "parent"})
    RunDirectory(parent).save_checkpoint("task", {"who": "parent"})
    child = load_config("quickstart", [f"run.dir={tmp_path / 'child'}", f"run.inherit=[{tmp_path / 'parent'}]"])
    run = RunDirectory(child)
    assert run.load_checkpoint("task")["who"] == "parent"
    run.save_checkpoint("intent", {"who": "child"})
    assert run.load_checkpoint("intent")["who"] == "child"
    assert run.checkpoint_path("task").parent == tmp_path / "child" / "checkpoints"  # writes stay in run.dir
    with pytest.raises(FileNotFoundError, match="no 'morl' checkpoint in .*child.*parent"):
        run.load_checkpoint("morl")


def test_inherit_rejects_bad_entries(tmp_path):
    with pytest.raises(FileNotFoundError, match="run.inherit names .*missing"):
        RunDirectory(load_config("quickstart", [f"run.dir={tmp_path}", f"run.inherit=[{tmp_path / 'missing'}]"]))
    with pytest.raises(ValueError, match="could not be converted|ListConfig|list"):
        RunDirectory(load_config("quickstart", [f"run.dir={tmp_path}", f"run.inherit={tmp_path}"]))


def test_yaml_defaults_start_from_the_package_configs_and_from_neighbouring_folders(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    (tmp_path / "a" / "base.yaml").write_text("defaults:\n  - /quickstart@_here_\n  - _self_\nfusion: {t_max: 0.7}\n")
    (tmp_path / "b" / "child.yaml").write_text("defaults:\n  - /a/base@_here_\n  - _self_\nfusion: {eta: 2.0}\n")
    config = load_config(tmp_path / "b" / "child.yaml")
    assert config["fusion"]["t_max"] == 0.7 and config["fusion"]["eta"] == 2.0
    assert config["env"]["registration"]["_target_"] == "torchrl_fusion.envs.registrations.grid"
    assert config["intent"]["features"] == "cell_onehot"  # the quickstart's


def test_paper_criteria_on_the_papers_highway_preference_row():
    # Table 4, preference: RUDDER adheres best (31.84); dynamic's 29.91 is within 15 % of it and its score within
    # 15 % of DQN's; RUDDER's score (28.45) is not; DQN does not adhere.
    results = {
        "dqn": _stats(desired_lane_visits=10.9, score=40.25),
        "rudder": _stats(desired_lane_visits=31.84, score=28.45),
        "morl": _stats(desired_lane_visits=11.58, score=38.14),
        "dynamic": _stats(desired_lane_visits=29.91, score=39.27),
    }
    marks = paper_criteria(HIGHWAY, results)
    assert marks["dynamic"] == {"task", "adherence:desired_lane_visits"}
    assert marks["rudder"] == {"adherence:desired_lane_visits"}
    assert marks["dqn"] == {"task"}


def test_the_target_verdict_needs_a_sample_that_supports_it():
    """The paper's Table 4 preference means (retention 0.976, gap closed (29.91 − 10.9) / (31.84 − 10.9) = 0.908):
    met on 10 seeds that agree, open on 3 seeds that scatter as Highway's do, missed when the interval lies below."""

    def row(noise, dynamic_visits=29.91):
        return _sample(
            dqn={"desired_lane_visits": [10.9 + e for e in noise], "score": [40.25 + e for e in noise]},
            rudder={"desired_lane_visits": [31.84 + e for e in noise], "score": [28.45 + e for e in noise]},
            dynamic={
                "desired_lane_visits": [dynamic_visits + 3 * e for e in noise],
                "score": [39.27 - e for e in noise],
            },
        )

    steady = target_verdict(HIGHWAY, row([0.0] * 10))
    assert steady["verdict"] == "met" and steady["seeds"] == 10
    assert steady["score"].startswith("retention 0.976 [0.976, 0.976] (target ≥ 0.95) — met")
    assert steady["adherence"] == ["desired_lane_visits gap closed vs rudder 0.908 [0.908, 0.908] (target ≥ 0.9) — met"]
    scattered = target_verdict(HIGHWAY, row([-2.0, 0.0, 2.0]))  # 3 seeds, t = 4.30: the interval spans the target
    assert scattered["verdict"] == "open" and scattered["score"].endswith("— open")
    behind = target_verdict(HIGHWAY, row([-0.1, 0.0, 0.1], dynamic_visits=15.0))  # gap closed ≈ 0.2: clearly short
    assert behind["verdict"] == "missed" and behind["adherence"][0].endswith("— missed")
    assert target_verdict(HIGHWAY, {"results": {}, "per_seed": {"dqn": []}}) is None  # no dynamic row: no target


def test_without_a_baseline_only_a_gain_below_zero_is_a_verdict():
    """The conflict rows evaluate DQN and dynamic only: no gap to measure, so a clear gain stays open."""
    gain = _sample(
        dqn={"desired_lane_visits": [10.0, 11.0, 12.0], "score": [40.0] * 3},
        dynamic={"desired_lane_visits": [20.0, 21.0, 22.0], "score": [40.0] * 3},
    )
    assert target_verdict(HIGHWAY, gain)["adherence"][0].startswith("desired_lane_visits gain over DQN +10.000")
    assert target_verdict(HIGHWAY, gain)["verdict"] == "open"
    loss = _sample(
        dqn={"desired_lane_visits": [20.0, 21.0, 22.0], "score": [40.0] * 3},
        dynamic={"desired_lane_visits": [10.0, 11.0, 12.0], "score": [40.0] * 3},
    )
    assert target_verdict(HIGHWAY, loss)["verdict"] == "missed"


def test_paper_criteria_lower_is_better_uses_the_dqn_range():
    # Table 4, avoidance: the paper marks dynamic's 0.19 against RUDDER's 0.00 (DQN 10.59).
    results = {
        "dqn": _stats(undesired_lane_visits=10.59, score=39.59),
        "rudder": _stats(undesired_lane_visits=0.0, score=18.43),
        "dynamic": _stats(undesired_lane_visits=0.19, score=38.80),
    }
    assert "adherence:undesired_lane_visits" in paper_criteria(HIGHWAY_AVOIDANCE, results)["dynamic"]
    assert "adherence:undesired_lane_visits" not in paper_criteria(HIGHWAY_AVOIDANCE, results)["dqn"]


def test_grid_preference_target_is_the_checkpoint_reading():
    def row(score):
        return _sample(
            dqn={"desired_visits": [0.1] * 3, "desired_reached": [0.05] * 3, "score": [1.0] * 3},
            morl={"desired_visits": [15.0] * 3, "desired_reached": [1.0] * 3, "score": [0.0] * 3},
            dynamic={"desired_visits": [2.0] * 3, "desired_reached": [0.92, 0.93, 0.94], "score": score},
        )

    met = target_verdict(GRID, row([0.995, 0.995, 0.995]))
    assert met["verdict"] == "met" and met["adherence"][0].startswith("desired_reached 0.930 [")
    assert target_verdict(GRID, row([0.98, 0.98, 0.98]))["verdict"] == "missed"  # below the score floor of 0.99


def _write(path: Path, data) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(data if isinstance(data, str) else yaml.safe_dump(data))


def _write_task_table(results: Path, tables: list[str], **task) -> None:
    """``results/manifest.yaml`` listing ``tables`` and a ``task_run`` folder training a tiny grid task run
    (``TINY_GRID``, ``task`` keys overridden) into ``res/task_run/task``."""
    overrides = {}
    for item in TINY_GRID:
        key, value = item.split("=")
        *sections, name = key.split(".")
        node = overrides
        for section in sections:
            node = node.setdefault(section, {})
        node[name] = yaml.safe_load(value)
    overrides["task"].update(task)
    _write(results / "manifest.yaml", {"tables": tables})
    _write(
        results / "task_run" / "reproduce.yaml",
        {"title": "task", "runs": [{"name": "task", "train": ["task"], "evaluate": False}]},
    )
    _write(
        results / "task_run" / "task.yaml",
        {"defaults": ["/quickstart@_here_", "_self_"], "run": {"dir": "res/task_run/task"}, **overrides},
    )


@pytest.mark.slow
def test_reproduce_trains_once_and_regenerates_the_same_tables(tmp_path, monkeypatch):
    """A task folder and a table that inherits it: trained, then an evaluation-only run gives identical tables."""
    monkeypatch.chdir(tmp_path)
    results = tmp_path / "res"
    _write_task_table(results, ["task_run", "table"])
    _write(
        results / "table" / "reproduce.yaml",
        {
            "title": "A tiny table",
            "runs": [
                {
                    "name": "preference",
                    "label": "Preference",
                    "train": ["intent", "morl"],
                    "paper": {"dqn": {"desired_visits": "0.085 ± 0.005"}},
                },
                {"name": "tmax", "label": "T_max = 1"},
                {
                    "name": "twin",
                    "label": "Twin",
                    "base": "preference.yaml",
                    "baselines_from": "preference",
                    "overrides": ["evaluate.methods=[dynamic]", "fusion.t_max=0.9"],
                },
            ],
        },
    )
    _write(
        results / "table" / "preference.yaml",
        {
            "defaults": ["/task_run/task@_here_", "_self_"],
            "run": {"dir": "res/table/preference", "inherit": ["res/task_run/task"]},
        },
    )
    _write(
        results / "table" / "tmax.yaml",
        {
            "defaults": ["/table/preference@_here_", "_self_"],
            "fusion": {"t_max": 1.0},
            "run": {"dir": "res/table/tmax", "inherit": ["res/table/preference", "res/task_run/task"]},
            "evaluate": {"methods": ["dynamic"]},
        },
    )
    trained = reproduce(train=True, results_dir=results, log=lambda *_: None)
    readme = (results / "table" / "README.md").read_text()
    assert (
        "## Preference" in readme
        and "## T_max = 1" in readme
        and "0.085 ± 0.005" in readme
        and "Target for dynamic" in readme
    )
    assert sorted(p.name for p in (results / "table" / "tmax" / "checkpoints").iterdir()) == []  # all inherited
    assert json.loads((results / "table" / "preference" / "timings.json").read_text()).keys() == {"intent", "morl"}
    task_checkpoint = torch.load(results / "task_run" / "task" / "checkpoints" / "task.pt", weights_only=True)
    again = reproduce(results_dir=results, log=lambda *_: None)
    assert again == trained
    assert (results / "table" / "README.md").read_text().split("evaluation ")[0] == readme.split("evaluation ")[0]
    assert (
        torch.load(results / "task_run" / "task" / "checkpoints" / "task.pt", weights_only=True)["state"]["frames"]
        == task_checkpoint["state"]["frames"]
    )
    one = reproduce(["table/tmax"], results_dir=results, log=lambda *_: None)
    assert one == {"table": {"tmax": trained["table"]["tmax"]}}
    assert "## Preference" in (results / "table" / "README.md").read_text()  # the other run's rows are kept
    with pytest.raises(ValueError, match="has no runs"):
        reproduce(["table/nope"], results_dir=results)
    # The twin evaluates dynamic only and borrows DQN, RUDDER and MORL (which do not read the fusion settings).
    twin = (results / "table" / "README.md").read_text().split("## Twin")[1]
    assert "| dqn ¹ |" in twin and "| morl ¹ |" in twin and "| dynamic |" in twin and "Target for dynamic" in twin
    assert json.loads((results / "table" / "twin" / "evaluation" / "results.json").read_text())["results"].keys() == {
        "dynamic"
    }
    calibration = (results / "CALIBRATION.md").read_text()
    assert (
        "| table/preference | calibrated (predicted" in calibration
        and "| table/preference | partly calibrated:" in calibration
    )
    assert "Rows per verdict:" in calibration and "Calibrated at least as well as hand-tuned in" in calibration
    summary = (results / "SUMMARY.md").read_text()
    assert "| table | Preference | dynamic |" in summary and "| table | T_max = 1 | dynamic |" in summary
    with pytest.raises(ValueError, match="unknown tables"):
        reproduce(["nope"], results_dir=results)


def test_an_inherited_checkpoint_trained_with_other_settings_is_refused(tmp_path):
    parent = load_config("quickstart", [f"run.dir={tmp_path / 'parent'}"])
    RunDirectory(parent).save_checkpoint("morl", {"actor": {}})
    same = load_config(
        "quickstart", [f"run.dir={tmp_path / 'same'}", f"run.inherit=[{tmp_path / 'parent'}]", "morl.updates=3000"]
    )
    assert RunDirectory(same).load_trained("morl") == {"actor": {}}
    other = load_config(
        "quickstart", [f"run.dir={tmp_path / 'other'}", f"run.inherit=[{tmp_path / 'parent'}]", "morl.alpha=0.3"]
    )
    with pytest.raises(ValueError, match=r"different 'morl' config \(changed: \['alpha'\]\)"):
        RunDirectory(other).load_trained("morl")


def test_no_gap_to_close_when_dqn_already_adheres():
    evaluated = _sample(
        dqn={"undesired_visits": [0.0] * 3, "score": [1.0] * 3},
        rudder={"undesired_visits": [0.0] * 3, "score": [0.0] * 3},
        dynamic={"undesired_visits": [0.0] * 3, "score": [1.0] * 3},
    )
    check = target_verdict(GRID_AVOIDANCE, evaluated)
    assert "no gap to close" in check["adherence"][0] and check["verdict"] == "met"
    worse = _sample(
        dqn={"undesired_visits": [0.0] * 3, "score": [1.0] * 3},
        rudder={"undesired_visits": [0.0] * 3, "score": [0.0] * 3},
        dynamic={"undesired_visits": [2.0, 2.1, 1.9], "score": [1.0] * 3},
    )
    check = target_verdict(GRID_AVOIDANCE, worse)  # nothing to close, but dynamic gave up what DQN had
    assert "dynamic adheres less than DQN by 2.000" in check["adherence"][0] and check["verdict"] == "missed"


def test_a_baseline_adhering_less_than_dqn_leaves_the_gap_undefined_not_closed():
    """Highway binary: RUDDER crashes early, so it visits lane 2 less than DQN on every seed. There is no gap for
    dynamic to close, and that must not read as "met": only the gain over DQN is judged (open at best)."""
    evaluated = _sample(
        dqn={"desired_lane_visits": [10.0, 11.0, 12.0], "score": [40.0] * 3},
        rudder={"desired_lane_visits": [3.0, 4.0, 5.0], "score": [6.0] * 3},
        dynamic={"desired_lane_visits": [13.0, 14.0, 15.0], "score": [40.0] * 3},
    )
    check = target_verdict(HIGHWAY, evaluated)
    assert check["adherence"] == [
        "desired_lane_visits gain over DQN +3.000 [+3.000, +3.000] (rudder adheres less than DQN: gap undefined) — open"
    ]
    assert check["verdict"] == "open"
    behind = _sample(
        dqn={"desired_lane_visits": [10.0, 11.0, 12.0], "score": [40.0] * 3},
        rudder={"desired_lane_visits": [3.0, 4.0, 5.0], "score": [6.0] * 3},
        dynamic={"desired_lane_visits": [8.0, 9.0, 10.0], "score": [40.0] * 3},
    )
    assert target_verdict(HIGHWAY, behind)["verdict"] == "missed"


@pytest.mark.slow
def test_every_committed_checkpoint_loads_into_the_model_its_config_builds(monkeypatch):
    """The committed results/ runs, with today's configs: each checkpoint's saved config (written before the hydra
    schema, upgraded on load) matches its run's config, and its weights fit the models the config builds."""
    from torchrl_fusion.pipeline.intent import load_intent_model
    from torchrl_fusion.pipeline.task import load_task_actor
    from torchrl_fusion.reproduction import expand_sweeps, run_config

    repo = Path(__file__).resolve().parents[1]
    monkeypatch.chdir(repo)  # the configs' run.dir and run.inherit are relative to the repository root
    manifest = yaml.safe_load((repo / "results" / "manifest.yaml").read_text())
    loaded = 0
    for folder in manifest["tables"] + (
        manifest.get("pending") or []
    ):  # pending folders' checkpoints are committed too
        for spec in expand_sweeps(yaml.safe_load((repo / "results" / folder / "reproduce.yaml").read_text())):
            config, _ = run_config(repo / "results", folder, spec)
            checkpoints = Path(config["run"]["dir"]) / "checkpoints"
            for stage in ("task", "intent", "morl"):
                if (checkpoints / f"{stage}.pt").exists():
                    {
                        "task": load_task_actor,
                        "morl": lambda c: load_task_actor(c, "morl"),
                        "intent": load_intent_model,
                    }[stage](config)
                    loaded += 1
    assert loaded >= 20


@pytest.mark.slow
def test_every_committed_calibration_matches_its_checkpoints(monkeypatch):
    """A fresh clone has no trajectory storage: each committed calibrated run must evaluate from its calibration.json,
    which it reuses only while the checkpoints' SHA-256, the intent section and the rules are those it was made from."""
    from torchrl_fusion.pipeline.calibration import CALIBRATION_FILE, _inputs, resolve_fusion
    from torchrl_fusion.reproduction import expand_sweeps, run_config

    repo = Path(__file__).resolve().parents[1]
    monkeypatch.chdir(repo)
    manifest = yaml.safe_load((repo / "results" / "manifest.yaml").read_text())
    checked = 0
    for folder in manifest["tables"]:
        for spec in expand_sweeps(yaml.safe_load((repo / "results" / folder / "reproduce.yaml").read_text())):
            config, _ = run_config(repo / "results", folder, spec)
            saved = Path(config["run"]["dir"]) / CALIBRATION_FILE
            if not saved.exists():
                continue
            payload = json.loads(saved.read_text())
            assert payload["inputs"] == _inputs(config, RunDirectory(config)), f"{saved} is stale"
            resolved, sources = resolve_fusion(config)
            assert {k: resolved["fusion"][k] for k in payload["settings"]} == payload["settings"]
            assert "calibrated" in sources["settings"].values()
            checked += 1
    assert checked >= 9


def test_a_sweep_expands_into_one_run_per_point_with_its_own_run_dir():
    from torchrl_fusion.reproduction import expand_sweeps, run_config

    table = {
        "runs": [
            {"name": "plain"},
            {
                "sweep": ["fusion.t_max=0.25,0.5", "fusion.eta=0.0,0.3"],
                "name": "tmax{fusion_t_max}_eta{fusion_eta}",
                "label": "T_max = {fusion_t_max}",
                "base": "../grid_table2/preference.yaml",
                "overrides": ["evaluate.seeds=3"],
            },
        ]
    }
    runs = expand_sweeps(table)
    assert [r["name"] for r in runs] == [
        "plain",
        "tmax0.25_eta0.0",
        "tmax0.25_eta0.3",
        "tmax0.5_eta0.0",
        "tmax0.5_eta0.3",
    ]
    assert (
        runs[3]["overrides"] == ["fusion.t_max=0.5", "fusion.eta=0.0", "evaluate.seeds=3"]
        and runs[3]["label"] == "T_max = 0.5"
    )
    repo = Path(__file__).resolve().parents[1]
    config, cite = run_config(repo / "results", "grid_sensitivity", runs[3])
    assert config["fusion"]["t_max"] == 0.5 and config["evaluate"]["seeds"] == 3
    assert config["run"]["dir"] == "results/grid_sensitivity/tmax0.5_eta0.0"
    assert config["run"]["inherit"] == ["results/grid_table2/preference", "results/grid/task"]
    assert cite.startswith("`results/grid_table2/preference.yaml` with `fusion.t_max=0.5")


@pytest.mark.slow
def test_a_committed_grid_table_regenerates_to_its_results_json(tmp_path, monkeypatch):
    """The evidence regenerates: ``grid_static_tmin/preference`` (static fusion at T_min, 10 seeds × 300 episodes on
    the committed checkpoints of ``results/grid`` and ``results/grid_table2``), evaluated again from a copy of
    ``results/`` whose evaluation of that run is deleted, gives its committed ``results.json`` table to the last digit.
    Evaluation is greedy on fixed weights, so it is deterministic on a given CPU; a CPU whose float reductions break
    an argmax tie differently would show here first (then this test's message names the metric). One run of the
    table, not its three: each takes about a minute on 2 cores, and the three differ only in the intent model."""
    import shutil

    repo = Path(__file__).resolve().parents[1]
    copy = tmp_path / "results"
    copy.mkdir()
    folders = ["grid", "grid_table2", "grid_static_tmin"]
    _write(copy / "manifest.yaml", {"tables": folders})
    for folder in folders:
        shutil.copytree(repo / "results" / folder, copy / folder, ignore=shutil.ignore_patterns("trajectories", "logs"))
    shutil.rmtree(copy / "grid_static_tmin" / "preference" / "evaluation")
    monkeypatch.chdir(tmp_path)  # the configs' run.dir and run.inherit are relative to the working directory
    reproduce(["grid_static_tmin/preference"], results_dir=copy, log=lambda *_: None)
    regenerated = json.loads((copy / "grid_static_tmin" / "preference" / "evaluation" / "results.json").read_text())
    committed = json.loads(
        (repo / "results" / "grid_static_tmin" / "preference" / "evaluation" / "results.json").read_text()
    )
    assert regenerated["scale"] == committed["scale"] == "10 seeds × 300 episodes"
    assert regenerated["results"] == committed["results"], (
        f"grid_static_tmin/preference: {regenerated['results']} != committed {committed['results']}"
    )
    assert regenerated["per_seed"] == committed["per_seed"]
    assert regenerated["checkpoints"] == committed["checkpoints"]  # what the committed rows were measured on


def test_the_committed_checkpoints_are_those_the_manifest_lists_and_hold_no_resume_state():
    """``results/checkpoints.sha256`` lists every committed checkpoint with its SHA-256 (a retrained or replaced
    checkpoint that was not re-listed fails here), and a published task checkpoint holds the actor's weights and
    bookkeeping only: the target network and the optimiser's moments stay in ``task_progress.pt``, never committed."""
    from torchrl_fusion.reproduction import CHECKPOINT_MANIFEST, checkpoint_digests

    results = Path(__file__).resolve().parents[1] / "results"
    listed = dict(reversed(line.split("  ", 1)) for line in (results / CHECKPOINT_MANIFEST).read_text().splitlines())
    assert checkpoint_digests(results) == listed
    assert len(listed) >= 20
    for name in listed:
        if name.endswith("task.pt"):
            state = torch.load(results / name, weights_only=True)["state"]
            assert set(state) <= {"actor", "frames", "iteration", "complete", "total_frames", "summary"}, name


@pytest.mark.slow
def test_trajectories_regenerate_by_one_command_checked_against_the_committed_policy(tmp_path, monkeypatch):
    """A fresh clone has no trajectory storage: ``regenerate_trajectories`` (``recipes/reproduce.py
    reproduce.regenerate_trajectories=true``) collects it again, the same episodes bit for bit, and refuses — moving
    nothing — when the retrained policy is not the committed one."""
    from torchrl_fusion.data import TrajectoryStorage
    from torchrl_fusion.reproduction import regenerate_trajectories

    monkeypatch.chdir(tmp_path)
    results = tmp_path / "res"
    _write_task_table(results, ["task_run"], total_frames=800, learning_starts=100)
    reproduce(train=True, results_dir=results, log=lambda *_: None)
    run_dir = results / "task_run" / "task"
    original = TrajectoryStorage.load(run_dir / "trajectories", writable=False)
    assert original.max_steps == original.num_steps  # published compact, whatever task.storage_steps says
    episodes = original.episodes(original.episode_ids)
    import shutil

    shutil.rmtree(run_dir / "trajectories")
    assert regenerate_trajectories(results_dir=results, log=lambda *_: None) == {"task_run/task": len(original)}
    again = TrajectoryStorage.load(run_dir / "trajectories", writable=False)
    assert (again.episodes(again.episode_ids) == episodes).all()
    assert regenerate_trajectories(results_dir=results, log=lambda *_: None) == {}  # present: nothing to do
    # A committed policy that this machine does not reproduce: an error, and nothing moved into the run.
    shutil.rmtree(run_dir / "trajectories")
    payload = torch.load(run_dir / "checkpoints" / "task.pt", weights_only=True)
    first = next(iter(payload["state"]["actor"]))
    payload["state"]["actor"][first] = payload["state"]["actor"][first] + 1e-3
    torch.save(payload, run_dir / "checkpoints" / "task.pt")
    with pytest.raises(
        RuntimeError,
        match=r"task_run/task: the retrained task policy differs from the committed one "
        r"\(largest weight difference 0.001",
    ):
        regenerate_trajectories(results_dir=results, log=lambda *_: None)
    assert not (run_dir / "trajectories").exists()


SHIPPED_STORAGES = {  # task folder: the runs whose intent models were trained on its committed storage
    "grid": ["grid_table2/preference", "grid_table2/mixed", "grid_table2/avoidance"],
    "pong": ["pong_table5/preference", "pong_binary/preference"],
    "highway": [
        "highway_table4/preference",
        "highway_table4/avoidance",
        "highway_table4/mixed",
        "highway_binary/preference",
        "highway_conflict/preference",
    ],
}


@pytest.mark.parametrize("task", sorted(SHIPPED_STORAGES))
def test_a_shipped_storage_holds_the_episodes_the_committed_models_were_trained_on(task, tmp_path, monkeypatch):
    """``results/<task>/task/trajectories`` is committed (compact: files sized to its steps): it is the committed task
    policy's storage (as many steps as the checkpoint's frames), each committed intent model's draw from it gives the
    labelled count and mean score its checkpoint recorded, and an intent model trains from it on a fresh clone."""
    from torchrl_fusion.data import TrajectoryStorage
    from torchrl_fusion.pipeline.intent import label_episodes, train_intent

    repo = Path(__file__).resolve().parents[1]
    monkeypatch.chdir(repo)
    storage = TrajectoryStorage.load(repo / "results" / task / "task" / "trajectories", writable=False)
    checkpoint = torch.load(repo / "results" / task / "task" / "checkpoints" / "task.pt", weights_only=True)["state"]
    assert storage.max_steps == storage.num_steps == checkpoint["frames"]
    for run in SHIPPED_STORAGES[task]:
        config = load_config(repo / "results" / f"{run}.yaml")
        committed = torch.load(Path(config["run"]["dir"]) / "checkpoints" / "intent.pt", weights_only=True)["state"]
        data = label_episodes(config, storage, torch.Generator().manual_seed(config["intent"]["seed"]))
        assert data.shape[0] == committed["labelled_episodes"], run
        assert float(data["score"][:, 0].mean()) == committed["summary"]["score_mean"], run
    first = SHIPPED_STORAGES[task][0]
    config = load_config(
        repo / "results" / f"{first}.yaml",
        [f"run.dir={tmp_path / 'retrained'}", "intent.updates=5", "intent.checkpoint_every=5"],
    )
    recorded = torch.load(repo / "results" / first / "checkpoints" / "intent.pt", weights_only=True)["state"]
    assert train_intent(config)["labelled_episodes"] == recorded["labelled_episodes"]
    assert (tmp_path / "retrained" / "checkpoints" / "intent.pt").exists()


def test_the_quickstart_judges_its_own_pattern_with_intervals():
    """The quickstart prints whether dynamic fusion keeps the task and follows the wish on its own seeds, with 95 %
    intervals: clear gains are ``met``, a loss ``missed``, a mixed sample ``open``."""
    from torchrl_fusion.pipeline.verdicts import pattern_check

    config = load_config("quickstart")

    def seeds(reached, scores):  # the grid's preference target reads desired_reached: the share of episodes visiting
        return [
            {"desired_visits": 2 * r, "undesired_visits": 0.0, "score": s, "desired_reached": r}
            for r, s in zip(reached, scores)
        ]

    clear = {
        "per_seed": {"dqn": seeds([0.04, 0.05, 0.045], [1, 1, 1]), "dynamic": seeds([0.94, 0.95, 0.945], [1, 1, 1])}
    }
    lines = pattern_check(config, clear)
    assert lines[0].startswith(
        "dynamic keeps the task: retention (return kept relative to DQN's) 1.000 [1.000, 1.000]"
    ) and lines[0].endswith("— met (3 seeds)")
    assert (
        lines[1].startswith("dynamic follows the wish: desired reached more than DQN by 0.900") and "— met" in lines[1]
    )
    worse = {
        "per_seed": {
            "dqn": seeds([0.94, 0.95, 0.945], [1, 1, 1]),
            "dynamic": seeds([0.04, 0.05, 0.045], [0.5, 0.6, 0.55]),
        }
    }
    assert all("— missed" in line for line in pattern_check(config, worse))
    mixed = {"per_seed": {"dqn": seeds([0.4, 0.5, 0.45], [1, 1, 1]), "dynamic": seeds([1.0, 0.1, 0.6], [1, 0.8, 1])}}
    assert all("— open" in line for line in pattern_check(config, mixed))


def _write_shared_task_table(results: Path) -> Path:
    """A manifest listing ``table``, whose ``preference.yaml`` inherits ``res/task``; that run's task and intent
    checkpoints are placeholder bytes (what the DQN check and the stale check hash). Returns its checkpoints dir."""
    _write(results / "manifest.yaml", {"tables": ["table"]})
    checkpoints = results / "task" / "checkpoints"
    checkpoints.mkdir(parents=True)
    for stage in ("task", "intent"):
        (checkpoints / f"{stage}.pt").write_bytes(stage.encode())
    _write(
        results / "table" / "preference.yaml",
        {"defaults": ["/quickstart@_here_", "_self_"], "run": {"dir": "res/table/preference", "inherit": ["res/task"]}},
    )
    return checkpoints


def test_dqn_is_borrowed_across_wishes_only_from_the_same_task_run_and_seeds(tmp_path, monkeypatch):
    """``dqn_from``: a run with another wish on the same task policy takes DQN's per-seed rows instead of replaying
    the same episodes; its calibrated twin (``baselines_from``) gets them through it; other seeds are refused."""
    from torchrl_fusion.reproduction.baselines import _with_borrowed_baselines

    monkeypatch.chdir(tmp_path)
    results = tmp_path / "res"
    _write_shared_task_table(results)
    avoidance = ["intent.mode=avoidance", "evaluate.methods=[rudder,dynamic]"]
    table = {
        "title": "borrowing",
        "runs": [
            {"name": "preference", "base": "preference.yaml"},
            {"name": "avoidance", "base": "preference.yaml", "dqn_from": "preference", "overrides": avoidance},
            {"name": "twin", "base": "preference.yaml", "baselines_from": "avoidance", "overrides": avoidance[:1]},
            {
                "name": "elsewhere",
                "base": "preference.yaml",
                "dqn_from": "preference",
                "overrides": ["evaluate.seed=7"],
            },
        ],
    }
    _write(results / "table" / "reproduce.yaml", table)
    dqn = {"undesired_visits": [1.0, 2.0], "score": [1.0, 1.0]}
    samples = {
        "preference": _sample(dqn=dqn, dynamic={"undesired_visits": [0.5, 0.5], "score": [1.0, 1.0]}),
        "avoidance": _sample(
            rudder={"undesired_visits": [0.0, 0.0], "score": [0.0, 0.0]},
            dynamic={"undesired_visits": [0.1, 0.2], "score": [1.0, 1.0]},
        ),
        "twin": _sample(dynamic={"undesired_visits": [0.3, 0.3], "score": [1.0, 1.0]}),
        "elsewhere": _sample(dynamic={"undesired_visits": [0.3, 0.3], "score": [1.0, 1.0]}),
    }
    for name, sample in samples.items():
        _write(results / "table" / name / "evaluation" / "results.json", json.dumps(sample))
    merged, borrowed = _with_borrowed_baselines(results, "table", table, table["runs"][1], samples["avoidance"])
    assert borrowed == {"dqn": "preference"} and list(merged["per_seed"]) == ["dqn", "rudder", "dynamic"]
    assert merged["per_seed"]["dqn"] == samples["preference"]["per_seed"]["dqn"]
    merged, borrowed = _with_borrowed_baselines(results, "table", table, table["runs"][2], samples["twin"])
    assert borrowed == {"dqn": "avoidance", "rudder": "avoidance"}  # DQN through the run it borrows from
    assert merged["per_seed"]["dynamic"] == samples["twin"]["per_seed"]["dynamic"]  # its own rows are kept
    with pytest.raises(
        ValueError, match=r"dqn_from 'preference' evaluated DQN on other inputs \(changed: \['evaluate'\]\)"
    ):
        _with_borrowed_baselines(results, "table", table, table["runs"][3], samples["elsewhere"])
    cycle = {"title": "cycle", "runs": [{**table["runs"][1], "dqn_from": "twin"}, table["runs"][2]]}
    with pytest.raises(ValueError, match="form a cycle"):
        _with_borrowed_baselines(results, "table", cycle, cycle["runs"][1], samples["twin"])
    # What counts is how each run was evaluated (its config_evaluate.yaml: command-line overrides included).
    evaluated = load_config("quickstart", ["run.dir=res/table/avoidance", "env.num_workers=3"])
    _write(results / "table" / "avoidance" / "config_evaluate.yaml", evaluated)
    with pytest.raises(ValueError, match=r"changed: \['env'\]"):
        _with_borrowed_baselines(results, "table", table, table["runs"][1], samples["avoidance"])


@pytest.mark.slow
def test_rows_measured_before_a_checkpoint_was_retrained_are_marked_stale_without_a_verdict(tmp_path, monkeypatch):
    """``results.json`` records the SHA-256 of the checkpoints it was measured on: once the intent model is retrained,
    SUMMARY.md and CALIBRATION.md say the run (and the calibrated twin that borrows its baselines) is stale and give no
    verdict, where the same rows on the recorded checkpoints are "met"; DQN borrowed across wishes stays valid."""
    from torchrl_fusion.pipeline.evaluation import checkpoint_digests
    from torchrl_fusion.reproduction import render_calibration, render_summary
    from torchrl_fusion.reproduction.baselines import _with_borrowed_baselines

    monkeypatch.chdir(tmp_path)
    results = tmp_path / "res"
    checkpoints = _write_shared_task_table(results)
    avoidance = ["intent.mode=avoidance", "evaluate.methods=[rudder,dynamic]"]
    table = {
        "title": "stale",
        "runs": [
            {"name": "preference", "base": "preference.yaml", "overrides": ["evaluate.methods=[dqn,dynamic]"]},
            {"name": "avoidance", "base": "preference.yaml", "dqn_from": "preference", "overrides": avoidance},
            {
                "name": "twin",
                "base": "preference.yaml",
                "baselines_from": "avoidance",
                "overrides": [avoidance[0], "evaluate.methods=[dynamic]"],
            },
        ],
    }
    _write(results / "table" / "reproduce.yaml", table)
    dqn = {"undesired_visits": [2.0] * 3, "desired_visits": [0.0] * 3, "desired_reached": [0.0] * 3, "score": [1.0] * 3}
    fused = {
        "undesired_visits": [0.0] * 3,
        "desired_visits": [1.0] * 3,
        "desired_reached": [1.0] * 3,
        "score": [1.0] * 3,
    }
    samples = {
        "preference": _sample(dqn=dqn, dynamic=fused),
        "avoidance": _sample(rudder={**fused, "score": [0.0] * 3}, dynamic=fused),
        "twin": _sample(dynamic=fused),
    }
    configs = {}
    for spec in table["runs"]:
        configs[spec["name"]] = load_config(
            results / "table" / "preference.yaml",
            [*spec["overrides"], f"run.dir=res/table/{spec['name']}", "run.inherit=[res/task]"],
        )
        sample = {**samples[spec["name"]], "checkpoints": checkpoint_digests(configs[spec["name"]])}
        _write(results / "table" / spec["name"] / "evaluation" / "results.json", json.dumps(sample))
    fresh = render_summary(results)
    assert "**stale**" not in fresh and fresh.count("| **met**:") == 3
    (checkpoints / "intent.pt").write_bytes(b"retrained")
    summary, calibration = render_summary(results), render_calibration(results)
    assert "| **met**:" not in summary and summary.count("**stale**: checkpoints changed since this evaluation") == 3
    assert "(intent, intent of 'avoidance')" in summary  # the twin: its own rows and the baselines it borrows
    assert "| stale |" in calibration and "0 met" not in calibration  # not counted as a verdict
    merged, borrowed = _with_borrowed_baselines(results, "table", table, table["runs"][1], samples["avoidance"])
    assert borrowed == {"dqn": "preference"} and merged["stale"] == []  # no record in this dict: nothing to compare
    recorded = json.loads((results / "table" / "avoidance" / "evaluation" / "results.json").read_text())
    merged, _ = _with_borrowed_baselines(results, "table", table, table["runs"][1], recorded)
    assert merged["stale"] == ["intent"]  # preference's stale intent does not touch the DQN rows it lends
    (checkpoints / "intent.pt").unlink()
    assert "checkpoints changed since this evaluation (intent)" in render_summary(results)  # missing counts too


def test_an_unfinished_evaluation_leaves_the_config_of_the_last_finished_one(tmp_path, monkeypatch):
    """``config_evaluate.yaml`` describes ``results.json`` (``dqn_from`` compares it): it is written with the results,
    so an evaluation stopped before its units finish leaves the previous evaluation's config in place."""
    from torchrl_fusion.pipeline.evaluation import EvaluationPlan

    monkeypatch.chdir(tmp_path)
    settings = ["fusion.t_task=0.6", "fusion.t_min=0.3", "fusion.t_max=1.0", "fusion.eta=0.0", "fusion.slope=1.0"]
    saved = tmp_path / "res" / "run" / "config_evaluate.yaml"
    saved.parent.mkdir(parents=True)
    saved.write_text("previous evaluation\n")
    plan = EvaluationPlan(load_config("quickstart", ["run.dir=res/run", *settings]))
    assert plan.units()  # nothing has run
    with pytest.raises(RuntimeError, match="have not finished"):
        plan.finish()
    assert saved.read_text() == "previous evaluation\n"
