"""Faults at the run-directory layer: planted payloads, two writers, inherited runs, nonsense settings.

Each test names the probe it answers (what main did before, under the same fault).
"""

import hashlib
import os
import pickle
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from torchrl_fusion.data import TrajectoryStorage
from torchrl_fusion.envs import GridNavigationEnv
from torchrl_fusion.pipeline import evaluate, load_config, train_intent, train_morl, train_task
from torchrl_fusion.pipeline.calibration import resolve_fusion
from torchrl_fusion.pipeline.run import RunDirectory

# Under pytest-xdist: the module-scoped tiny run, built once on one worker.
pytestmark = pytest.mark.xdist_group("faults_tiny_run")

REPO = Path(__file__).resolve().parents[1]
TINY = [
    "task.total_frames=1200",
    "task.learning_starts=200",
    "task.eps_anneal_frames=600",
    "task.eval_every=5",
    "task.eval_episodes=2",
    "task.storage_steps=4000",
    "intent.episodes=40",
    "intent.updates=20",
    "morl.updates=20",
    "evaluate.seeds=1",
    "evaluate.episodes=4",
    "evaluate.num_envs=4",
    "evaluate.methods=[dqn,dynamic]",
    # The predicted front's fitted Q evaluation at a test's scale (3000 updates by default: ~20 s a calibration).
    "fusion.calibration.fitted_updates=60",
    "fusion.continuation_updates=60",  # the continuation values the front compares (intent_values: auto)
]


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("faults") / "run"
    config = load_config("quickstart", [f"run.dir={run_dir}", *TINY])
    train_task(config)
    train_intent(config)
    train_morl(config)
    evaluate(config)
    return config, run_dir


class _Payload:
    """Unpickling this runs code: it creates the file named by ``marker``."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def _read_everything(config: dict) -> None:
    """What the stages read from a run directory: the finished stages (each loads its checkpoint and the storage), the
    fusion settings (``calibration.json``, else the storage and both checkpoints) and the storage itself."""
    for read in (train_task, train_intent, train_morl, resolve_fusion, lambda c: RunDirectory(c).open_trajectories()):
        try:
            read(config)
        except Exception:  # refused: an error is the right answer to a planted file
            pass


def test_a_payload_in_any_file_of_a_run_directory_is_refused_not_executed(tiny_run, tmp_path):
    """Before: ``task.pt`` with a pickled payload ran a shell command during ``evaluate`` (``torch.load(weights_only=False)``),
    and ``trajectories/prefetch.pkl`` ran during ``train_morl`` (torchrl's ``ReplayBuffer.loads`` unpickles it).

    Now: every file the run directory holds is replaced, one at a time, by a pickle (``torch.save`` for checkpoints, a
    YAML ``!!python/object`` tag for configs) whose unpickling would create a marker file; every stage that reads the run
    directory then runs, and the marker never appears. Pickles planted beside the storage are never opened.
    """
    config, run_dir = tiny_run
    marker = tmp_path / "executed"
    payload = pickle.dumps(_Payload(marker))
    files = sorted(p for p in run_dir.rglob("*") if p.is_file() and not p.name.startswith("."))
    assert {
        "task.pt",
        "intent.pt",
        "morl.pt",
        "trajectories.json",
        "scores.json",
        "calibration.json",
        "episode_id.memmap",
    } <= {p.name for p in files}
    for path in files:
        original = path.read_bytes()
        if path.suffix == ".pt":
            torch.save({"stage": path.stem, "state": _Payload(marker)}, path)
        elif path.suffix in (".yaml", ".yml"):
            path.write_text(f"!!python/object/apply:builtins.open [{str(marker)!r}, w]\n")
        else:
            path.write_bytes(payload)
        _read_everything(config)
        assert not marker.exists(), f"a payload planted in {path.relative_to(run_dir)} ran"
        path.write_bytes(original)
    for planted in (
        "trajectories/prefetch.pkl",
        "trajectories/storage/other.pickle",
        "trajectories/storage/next/pickle.pkl",
        "trajectories/writer/metadata.pkl",
    ):
        (run_dir / planted).parent.mkdir(parents=True, exist_ok=True)
        (run_dir / planted).write_bytes(payload)
    _read_everything(config)
    assert not marker.exists()
    # The run directory is intact after all this: the storage opens and the checkpoints load.
    assert len(RunDirectory(config).open_trajectories()) > 0 and RunDirectory(config).load_checkpoint("intent")


@pytest.mark.slow
def test_two_train_task_processes_on_one_run_dir(tmp_path):
    """Before: two ``train_task`` on one run.dir, the second 7 s later, shared ``task.pt.tmp``; one crashed, the storage
    ended with 59 torn episodes and ids in two segments while the survivor exited 0.

    Now: the second fails at once with one line naming the holder's pid and writes nothing; the first finishes whole.
    """
    run_dir = tmp_path / "run"
    command = [
        sys.executable,
        str(REPO / "recipes" / "train_task.py"),
        "--config-name",
        "quickstart",
        f"run.dir={run_dir}",
        *TINY[:6],
        "task.total_frames=3000",
    ]
    first = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    lock = run_dir / ".task.lock"
    deadline = time.time() + 120
    while not (lock.exists() and lock.read_text().startswith("pid")):
        assert first.poll() is None and time.time() < deadline, "the first train_task never took its lock"
        time.sleep(0.1)
    second = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert second.returncode == 2
    assert (
        second.stderr.strip().splitlines()[-1] == f"error: {run_dir} is in use by pid {first.pid} (stage 'task'); "
        f"wait for it, or use another run.dir."
    )
    assert first.wait(timeout=300) == 0, first.stderr.read()[-2000:]
    storage = TrajectoryStorage.load(run_dir / "trajectories", writable=False)
    state = torch.load(run_dir / "checkpoints" / "task.pt", weights_only=True)["state"]
    assert state["complete"] and state["frames"] == storage.num_steps
    assert storage.episode_ids.tolist() == list(range(len(storage)))
    assert not list((run_dir / "checkpoints").glob("*.tmp"))


def _snapshot(root: Path) -> dict:
    return {
        str(p.relative_to(root)): (hashlib.sha256(p.read_bytes()).hexdigest(), p.stat().st_mtime_ns)
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def test_an_inherited_run_is_only_read_even_when_read_only(tiny_run, tmp_path):
    """Before: ``train_intent`` with ``run.inherit`` wrote the parent's ``scores.json``, and failed on a read-only parent.

    Now: with the parent's files and folders made read-only, a child run trains its own intent model and MORL baseline
    and evaluates (calibrating) from the parent's storage and task policy; no byte or mtime of the parent changes.
    """
    _, parent = tiny_run
    before = _snapshot(parent)
    modes = {p: p.stat().st_mode for p in [parent, *parent.rglob("*")]}
    for path in modes:
        path.chmod(modes[path] & ~(stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH))
    try:
        child = load_config(
            "quickstart",
            [f"run.dir={tmp_path / 'child'}", f"run.inherit=[{parent}]", *TINY, "intent.updates=21", "morl.alpha=0.3"],
        )
        assert train_intent(child)["labelled_episodes"] == 40
        train_morl(child)
        evaluate(child)
    finally:
        for path, mode in modes.items():
            path.chmod(mode)
    assert _snapshot(parent) == before
    assert (tmp_path / "child" / "checkpoints" / "intent.pt").exists()
    assert (tmp_path / "child" / "calibration.json").exists()


@pytest.mark.parametrize(
    "override, message",
    [
        ("task.total_frames=-5", "task.total_frames must be > 0, got -5"),
        ("task.storage_steps=0", "task.storage_steps must be > 0, got 0"),
        ("task.seed=-1", r"task.seed must lie in \[0, 2147483647\], got -1"),
        ("intent.seed=4294967296", r"intent.seed must lie in \[0, 2147483647\], got 4294967296"),
        ("intent.episodes=0", "intent.episodes must be a count >= 1, 'all' or a fraction in \\(0, 1\\], got 0"),
        ("evaluate.seeds=0", "evaluate.seeds must be > 0, got 0"),
        ("evaluate.episodes=-3", "evaluate.episodes must be > 0, got -3"),
    ],
)
def test_nonsense_sizes_and_seeds_are_refused_before_anything_is_written(tmp_path, override, message):
    """Before: ``task.total_frames=-5`` wrote a "complete" checkpoint of an untrained network; ``evaluate.seeds=0``
    replaced a results table with ``nan ± nan``."""
    from torchrl_fusion.pipeline import ConfigError

    with pytest.raises(ConfigError, match=message):
        load_config("quickstart", [f"run.dir={tmp_path / 'run'}", override])
    assert not (tmp_path / "run").exists()


def test_a_finished_stage_is_not_run_again(tiny_run):
    """Before: a finished ``train_intent`` retrained all its updates when run again."""
    config, run_dir = tiny_run
    checkpoints = {
        stage: (run_dir / "checkpoints" / f"{stage}.pt").stat().st_mtime_ns for stage in ("task", "intent", "morl")
    }
    assert train_intent(config)["resumed"] and train_morl(config)["resumed"] and train_task(config)["resumed"]
    assert {stage: (run_dir / "checkpoints" / f"{stage}.pt").stat().st_mtime_ns for stage in checkpoints} == checkpoints


def test_a_non_finite_model_is_never_saved_over_a_good_one(tmp_path):
    from torchrl_fusion.pipeline import load_config
    from torchrl_fusion.pipeline.run import RunDirectory

    run = RunDirectory(load_config("quickstart", [f"run.dir={tmp_path}"]))
    run.save_checkpoint("intent", {"model": {"w": torch.ones(3)}})
    with pytest.raises(ValueError, match=r"non-finite state\['model'\]\['w'\]; not saved \(the previous intent.pt"):
        run.save_checkpoint("intent", {"model": {"w": torch.tensor([1.0, float("nan"), 2.0])}})
    assert torch.equal(run.load_checkpoint("intent")["model"]["w"], torch.ones(3))


def test_one_writer_per_stage_and_no_writes_to_an_inherited_run(tmp_path):
    """Before: two train_task on one run.dir shared task.pt.tmp and tore the storage; train_intent with run.inherit wrote
    the parent's scores.json."""
    from torchrl_fusion.pipeline import load_config, train_intent
    from torchrl_fusion.pipeline.run import RunDirectory

    parent = tmp_path / "parent"
    storage = TrajectoryStorage(10_000, parent / "trajectories")
    for seed in range(10):
        storage.extend(GridNavigationEnv(start=None, target=None, seed=seed).rollout(25))
    storage.set_scores([0], [1.0], name="parent")
    scores_before = (parent / "trajectories" / "scores.json").read_bytes()
    child = load_config(
        "quickstart",
        [f"run.dir={tmp_path / 'child'}", f"run.inherit=[{parent}]", "intent.episodes=8", "intent.updates=2"],
    )
    run = RunDirectory(child)
    with run.lock("intent"):
        with pytest.raises(
            RuntimeError, match=rf"{tmp_path / 'child'} is in use by pid {os.getpid()} \(stage 'intent'\)"
        ):
            train_intent(child)
    assert train_intent(child)["labelled_episodes"] == 8  # the lock is released
    assert (parent / "trajectories" / "scores.json").read_bytes() == scores_before
    with pytest.raises(ValueError, match="opened read-only"):
        run.open_trajectories().extend(GridNavigationEnv().rollout(25, break_when_any_done=True))


def _refusal(config: dict, stage: str, capsys) -> str:
    """The one line ``stage`` prints when it refuses ``config`` (exit 2, no traceback)."""
    from omegaconf import OmegaConf

    from torchrl_fusion.pipeline import stages
    from torchrl_fusion.pipeline.cli import run_stage

    with pytest.raises(SystemExit) as exit_:
        run_stage(getattr(stages, stage.upper()), OmegaConf.create(config))
    err = capsys.readouterr().err.strip()
    assert exit_.value.code == 2 and "Traceback" not in err and len(err.splitlines()) == 1, err
    assert err.startswith("error: ")
    return err


@pytest.mark.parametrize(
    "damage, message",
    [
        ('{"0": NaN}', "the score must be a number, got 'NaN'"),
        ('{"0": 1, "0": 2}', "duplicate key '0'"),
        ('{"99999": 1.0}', "unknown episode ids [99999]"),
    ],
)
def test_a_bad_score_file_is_one_line_naming_it(tiny_run, tmp_path, capsys, damage, message):
    """Found by ``benchmarks/probe_faults.py``: the score file's checks named the problem, but as a traceback."""
    config, _ = tiny_run
    scores = tmp_path / "scores.json"
    scores.write_text(damage)
    user = load_config("quickstart", [f"run.dir={config['run']['dir']}", *TINY, f"intent.score_file={scores}"])
    err = _refusal(user, "train_intent", capsys)
    assert str(scores) in err and message in err


@pytest.mark.parametrize("field, value", [("observation", 0.0), ("action", 99)])
def test_damaged_stored_content_is_one_line_naming_the_field(tiny_run, tmp_path, capsys, field, value):
    """A storage whose committed content changed (its checksum) is refused by the stage as one line naming the file."""
    import shutil

    config, run_dir = tiny_run
    copy = tmp_path / "run"
    shutil.copytree(run_dir, copy)
    memmap = copy / "trajectories" / "storage" / f"{field}.memmap"
    dtype = torch.float32 if field == "observation" else torch.int64
    data = torch.from_file(str(memmap), shared=True, size=memmap.stat().st_size // dtype.itemsize, dtype=dtype)
    data[:16] = value
    damaged = load_config("quickstart", [f"run.dir={copy}", *TINY, "intent.resume=false"])
    err = _refusal(damaged, "train_intent", capsys)
    assert field in err and "episodes" in err


def test_a_run_inheriting_itself_is_refused(tiny_run, capsys):
    config, run_dir = tiny_run
    err = _refusal(
        load_config("quickstart", [f"run.dir={run_dir}", *TINY, f"run.inherit=[{run_dir}]"]), "evaluate", capsys
    )
    assert "run.inherit names run.dir itself" in err
