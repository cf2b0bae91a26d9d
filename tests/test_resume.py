"""Killed with SIGKILL and started again with the same command, training continues where it stopped."""

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from torchrl_fusion.data import TrajectoryStorage, resize_trajectories

REPO = Path(__file__).resolve().parents[1]


def recipe(stage, run_dir, *overrides):
    return [
        sys.executable,
        str(REPO / "recipes" / f"{stage}.py"),
        "--config-name",
        "quickstart",
        f"run.dir={run_dir}",
        *overrides,
    ]


def kill_when(ready, process: subprocess.Popen, what: str, timeout: float = 240) -> None:
    """SIGKILLs ``process`` as soon as ``ready()`` holds (polled, no fixed sleep)."""
    deadline = time.time() + timeout
    while not ready():
        assert process.poll() is None, f"the process ended (rc {process.returncode}) before {what}"
        assert time.time() < deadline, f"{what} did not happen within {timeout} s"
        time.sleep(0.05)
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    assert process.returncode == -signal.SIGKILL, "the process finished before it could be killed"


def _stored_beyond_checkpoint(run: Path) -> bool:
    """A progress checkpoint exists and the storage already holds episodes collected after it."""
    checkpoint = run / "checkpoints" / "task_progress.pt"
    try:
        frames = torch.load(checkpoint, weights_only=True)["state"]["frames"]
        return TrajectoryStorage.load(run / "trajectories", writable=False).num_steps > frames
    except (FileNotFoundError, RuntimeError, EOFError, ValueError):  # not written yet, or being replaced
        return False


def load_state(path: Path) -> dict:
    return torch.load(path, weights_only=True)["state"]


@pytest.mark.slow
def test_train_task_and_train_intent_resume_after_sigkill(tmp_path):
    run = tmp_path / "run"
    task_args = ["task.total_frames=2400", "task.eval_every=5", "task.learning_starts=200", "task.eval_episodes=2"]
    process = subprocess.Popen(
        recipe("train_task", run, *task_args), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    kill_when(lambda: _stored_beyond_checkpoint(run), process, "the first checkpoint and episodes after it")
    before = TrajectoryStorage.load(run / "trajectories")
    interrupted = load_state(run / "checkpoints" / "task_progress.pt")
    assert not (run / "checkpoints" / "task.pt").exists() and interrupted["frames"] < 2400  # published only at the end
    old_ids, old_episodes = before.episode_ids, before.episodes(before.episode_ids)

    result = subprocess.run(recipe("train_task", run, *task_args), capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-2000:]
    after = TrajectoryStorage.load(run / "trajectories")
    final = load_state(run / "checkpoints" / "task.pt")
    assert final["complete"] and final["frames"] > interrupted["frames"]
    assert final["frames"] == after.num_steps  # every collected step is stored once
    assert not (run / "checkpoints" / "task_progress.pt").exists() and set(final) == {
        "actor",
        "frames",
        "iteration",
        "complete",
        "total_frames",
        "summary",
    }  # evaluation's needs, no optimiser state
    assert after.episode_ids.tolist() == list(range(len(after)))  # no episode lost or duplicated
    assert len(after) > len(before)
    assert (after.episodes(old_ids) == old_episodes).all()  # the episodes from before the kill are untouched
    assert final["iteration"] > interrupted["iteration"]
    rerun = subprocess.run(recipe("train_task", run, *task_args), capture_output=True, text=True, timeout=600)
    assert "nothing to do" in rerun.stdout  # a finished run is not trained again
    assert TrajectoryStorage.load(run / "trajectories").episode_ids.tolist() == after.episode_ids.tolist()
    # Published compact (as results/ ships it), then asked for more frames: the storage grows and training goes on.
    assert resize_trajectories(run / "trajectories").max_steps == after.num_steps
    more = [*task_args[1:], "task.total_frames=3200"]
    result = subprocess.run(recipe("train_task", run, *more), capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-2000:]
    grown = TrajectoryStorage.load(run / "trajectories")
    assert grown.num_steps == load_state(run / "checkpoints" / "task.pt")["frames"] > after.num_steps
    assert (grown.episodes(after.episode_ids) == after.episodes(after.episode_ids)).all()

    # train_intent: kill after its first progress checkpoint, resume, and compare with an uninterrupted run.
    reference = tmp_path / "reference"
    shutil.copytree(run, reference)
    intent_args = ["intent.episodes=100", "intent.updates=300", "intent.checkpoint_every=50"]
    process = subprocess.Popen(
        recipe("train_intent", run, *intent_args), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    kill_when((run / "checkpoints" / "intent_progress.pt").exists, process, "the first intent progress checkpoint")
    assert not (run / "checkpoints" / "intent.pt").exists()
    assert load_state(run / "checkpoints" / "intent_progress.pt")["update"] < 300
    for directory in (run, reference):
        result = subprocess.run(
            recipe("train_intent", directory, *intent_args), capture_output=True, text=True, timeout=600
        )
        assert result.returncode == 0, result.stderr[-2000:]
    assert not (run / "checkpoints" / "intent_progress.pt").exists()
    resumed = load_state(run / "checkpoints" / "intent.pt")["model"]
    uninterrupted = load_state(reference / "checkpoints" / "intent.pt")["model"]
    assert all(torch.equal(resumed[k], uninterrupted[k]) for k in uninterrupted)


@pytest.mark.slow
def test_ctrl_c_stops_a_stage_with_exit_130_and_says_how_to_resume(tmp_path):
    """SIGINT (Ctrl-C) during train_task: exit status 130, one line saying what is kept and that the same command
    resumes, no traceback; the same command then finishes the stage."""
    run = tmp_path / "run"
    args = ["task.total_frames=2400", "task.eval_every=5", "task.learning_starts=200", "task.eval_episodes=2"]
    # SIGINT as a terminal delivers it: a runner started in the background of a non-interactive shell (`... &`) passes
    # SIGINT on as ignored, and a Python started so never raises KeyboardInterrupt (the stage then ran to the end).
    process = subprocess.Popen(
        recipe("train_task", run, *args),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.time() + 240
    while not (run / "trajectories" / "trajectories.json").exists() or not _stored_beyond_checkpoint(run):
        assert process.poll() is None and time.time() < deadline, "train_task ended before it could be interrupted"
        time.sleep(0.05)
    for _ in range(3):  # as a user would press Ctrl-C again if a library swallowed the first one
        process.send_signal(signal.SIGINT)
        try:
            _, stderr = process.communicate(timeout=20)
            break
        except subprocess.TimeoutExpired:
            continue
    else:
        process.kill()
        raise AssertionError("train_task did not stop after three SIGINTs")
    stderr = stderr.decode()
    assert process.returncode == 130, stderr[-2000:]
    assert "interrupted: train_task stopped" in stderr and "Run the same command again to resume" in stderr
    assert "Traceback" not in stderr, stderr[-2000:]
    resumed = subprocess.run(recipe("train_task", run, *args), capture_output=True, text=True, timeout=600)
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    assert load_state(run / "checkpoints" / "task.pt")["complete"]
