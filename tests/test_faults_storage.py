"""Faults at the storage layer: kills at random instants, damaged files, payloads, bad scores.

Each test names the probe it answers (what main did before, under the same fault).
"""

import json
import multiprocessing
import os
import random
import signal
import time
from pathlib import Path

import pytest
import torch

from torchrl_fusion.data import StorageDamaged, TrajectoryStorage, read_score_file
from torchrl_fusion.envs import GridNavigationEnv

KILL_ARGS = [
    "task.total_frames=8000",
    "task.learning_starts=200",
    "task.eps_anneal_frames=1200",
    "task.eval_every=4",
    "task.eval_episodes=2",
    "task.frames_per_batch=40",
    "task.episodes_per_batch=4",
    "task.storage_steps=20000",
]


def _train_task_child(run_dir: str, seed: int, log: str) -> None:
    """``train_task`` with each storage write stretched and marked, so that kills land inside writes often.

    ``run_dir/.writing`` holds the number of episodes of the extend in progress (from its start to its commit). The
    child's output goes to ``log`` (shown if it fails).
    """
    import sys
    import traceback

    sys.stdout = sys.stderr = open(log, "w", buffering=1)
    from torchrl_fusion.data import trajectories
    from torchrl_fusion.pipeline import load_config, train_task

    marker = Path(run_dir) / ".writing"
    extend, commit = trajectories.TrajectoryStorage.extend, trajectories.TrajectoryStorage._commit
    rng = random.Random(seed)

    def marked_extend(self, episodes):
        marker.write_text(str(int(episodes.get(("next", "done")).sum())))
        out = extend(self, episodes)
        marker.unlink()
        return out

    def slow_commit(self):
        time.sleep(rng.uniform(0.02, 0.1))  # the window between the steps' write and the index's commit
        commit(self)

    trajectories.TrajectoryStorage.extend, trajectories.TrajectoryStorage._commit = marked_extend, slow_commit
    try:
        train_task(load_config("quickstart", [f"run.dir={run_dir}", *KILL_ARGS]))
    except BaseException:
        traceback.print_exc()
        raise


def _join_until(process, condition, timeout: float) -> None:
    deadline = time.time() + timeout
    while process.is_alive() and not condition() and time.time() < deadline:
        time.sleep(0.002)


def _committed(path: Path) -> TrajectoryStorage | None:
    return TrajectoryStorage.load(path, writable=False) if (path / "trajectories.json").exists() else None


def _assert_whole_episodes(storage: TrajectoryStorage) -> None:
    if len(storage) == 0:  # killed before the first commit: an empty storage, nothing torn
        assert storage.num_steps == 0
        return
    data = storage.episodes(storage.episode_ids)
    lengths = data["mask"].sum(-1)
    assert storage.episode_ids.tolist() == list(range(len(storage)))
    assert int(lengths.sum()) == storage.num_steps
    done = data["next", "done"].squeeze(-1) & data["mask"]
    assert done.sum(-1).eq(1).all() and done.gather(-1, (lengths - 1).unsqueeze(-1)).all()
    assert (data["step"][data["mask"]] == torch.arange(data.shape[1]).expand(data.shape)[data["mask"]]).all()


@pytest.mark.slow
def test_train_task_survives_kills_at_random_instants(tmp_path):
    """Before: a SIGKILL during a storage write left ``storage/next/meta.json`` at 0 bytes and every later run failed
    with a bare ``JSONDecodeError``; the only way out, ``task.resume=false``, deleted every stored episode.

    Now: ``train_task`` is killed (SIGKILL) at 16 random instants, every 4th one aimed inside a storage write,
    and started again with the same command each time. After every kill the storage opens, every episode committed
    before is still there unchanged, only the torn extend's episodes are missing; the finished run stores every
    collected step once.
    """
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload(["torchrl_fusion.pipeline", "torchrl_fusion.data"])  # a child starts in ~0.1 s
    rng = random.Random(0)
    figures = {"kills": 0, "kills_in_write": 0, "episodes_torn": 0, "runs": 0, "episodes_final": []}
    while figures["kills"] < 16:  # a run that finishes before its 16th kill is followed by another
        run_dir = tmp_path / f"run{figures['runs']}"
        before = None  # the episodes committed at the previous kill
        while True:
            log = tmp_path / f"child{figures['kills']}_{figures['runs']}.log"
            process = context.Process(target=_train_task_child, args=(str(run_dir), rng.randrange(10**6), str(log)))
            process.start()
            if figures["kills"] >= 16:
                process.join(timeout=300)  # the last start runs to the end
            elif figures["kills"] % 4 == 3:  # every 4th kill waits for a storage write to begin, then lands inside it
                _join_until(process, (run_dir / ".writing").exists, timeout=60)
                time.sleep(rng.uniform(0.0, 0.01))
            else:
                process.join(timeout=rng.uniform(0.3, 3.0))
            if process.exitcode is None:
                os.kill(process.pid, signal.SIGKILL)
                process.join()
                figures["kills"] += 1
                marker = run_dir / ".writing"
                if marker.exists():
                    figures["kills_in_write"] += 1
                    figures["episodes_torn"] += int(marker.read_text() or 0)
                    marker.unlink()
            else:
                assert process.exitcode == 0, (
                    f"train_task failed after {figures['kills']} kills (exit {process.exitcode}):\n"
                    + (log.read_text()[-3000:] if log.exists() else "(no output)")
                )
            after = _committed(run_dir / "trajectories")
            if after is not None:
                _assert_whole_episodes(after)
                if before is not None:  # nothing committed is lost or changed
                    assert len(after) >= len(before)
                if before is not None and len(before):  # (a never-written storage has no fields to compare)
                    assert (after.episodes(before.episode_ids) == before.episodes(before.episode_ids)).all()
                before = after
            if process.exitcode == 0:
                break
        state = torch.load(run_dir / "checkpoints" / "task.pt", weights_only=True)["state"]
        assert state["complete"] and state["frames"] == before.num_steps  # every collected step stored once
        figures["runs"] += 1
        figures["episodes_final"].append(len(before))
    print("kill test:", json.dumps(figures))
    assert figures["kills_in_write"] >= 4, figures  # 4 aimed at writes, the others where they fall


def _stored(tmp_path, episodes=3) -> Path:
    path = tmp_path / "store"
    storage = TrajectoryStorage(1_000, path)
    for seed in range(episodes):
        storage.extend(GridNavigationEnv(start=None, target=None, seed=seed).rollout(25))
    storage.set_scores(storage.episode_ids, torch.arange(episodes).float())
    return path


def test_damaged_files_are_errors_naming_them(tmp_path):
    """Before: empty metadata files gave a bare JSONDecodeError; a truncated ``observation.memmap`` loaded silently as
    zeros; a deleted memmap gave a raw traceback."""
    path = _stored(tmp_path)
    reference = TrajectoryStorage.load(path, writable=False)
    # torchrl's own metadata is not read any more: emptying it changes nothing.
    for meta in (path / "storage").rglob("meta.json"):
        meta.write_text("")
    assert (TrajectoryStorage.load(path).episodes([0, 1, 2]) == reference.episodes([0, 1, 2])).all()

    observation = path / "storage" / "observation.memmap"
    good = observation.read_bytes()
    observation.write_bytes(good[: len(good) // 2])
    with pytest.raises(ValueError, match=rf"damaged: {observation} has \d+ bytes, .* takes \d+ — truncated"):
        TrajectoryStorage.load(path)
    observation.unlink()
    with pytest.raises(FileNotFoundError, match=rf"damaged: {observation} is missing"):
        TrajectoryStorage.load(path)
    observation.write_bytes(good)

    episode_ids = path / "storage" / "episode_id.memmap"
    ids = torch.from_file(str(episode_ids), shared=True, size=1_000, dtype=torch.int64)
    ids[0] = 7
    with pytest.raises(ValueError, match=r"damaged: .*episode_id.memmap holds episode ids"):
        TrajectoryStorage.load(path)
    ids[0] = 0

    index = path / "trajectories.json"
    good_index = index.read_text()
    index.write_text("")
    with pytest.raises(ValueError, match=rf"{index} is not valid JSON"):
        TrajectoryStorage.load(path)
    index.write_text(good_index.replace('"num_steps": ', '"num_steps": -'))
    with pytest.raises(ValueError, match="'num_steps' must be an integer >= 0"):
        TrajectoryStorage.load(path)
    index.write_text(good_index)
    (path / "scores.json").write_text(json.dumps({"score": {"0": 1.0, "9": 2.0}}))
    with pytest.raises(ValueError, match=r"scores 'score' of episodes \[9\] that the storage does not hold"):
        TrajectoryStorage.load(path)
    (path / "scores.json").write_text(json.dumps({"score": {"0": "NaN"}}))
    with pytest.raises(ValueError, match="the score must be a number"):
        TrajectoryStorage.load(path)


def test_a_storage_is_never_reset_by_opening_it_anew(tmp_path):
    path = _stored(tmp_path)
    with pytest.raises(FileExistsError, match="already holds a trajectory storage with 3 episodes; open it with"):
        TrajectoryStorage(1_000, path)
    with pytest.raises(ValueError, match="created with max_steps=1000, not 50"):
        TrajectoryStorage.load(path, max_steps=50)
    assert len(TrajectoryStorage.load(path)) == 3


def test_episodes_with_other_fields_are_refused(tmp_path):
    storage = TrajectoryStorage.load(_stored(tmp_path))
    episode = GridNavigationEnv(start=None, target=None, seed=5).rollout(25)
    with pytest.raises(ValueError, match=r"do not have the stored fields: missing \['observation'\]"):
        storage.extend(episode.exclude("observation"))
    assert len(TrajectoryStorage.load(tmp_path / "store")) == 3


def test_a_format_1_storage_is_refused_naming_how_to_import_it(tmp_path):
    """A storage written before the index (torchrl's ``storage.dumps`` metadata) is refused in one line that says how
    to import its steps; the way it names works."""
    from torchrl.data import LazyMemmapStorage, ReplayBuffer

    path = tmp_path / "old"
    rollouts = [GridNavigationEnv(start=None, target=None, seed=seed).rollout(25) for seed in range(2)]
    reference = TrajectoryStorage(1_000)
    for rollout in rollouts:
        reference.extend(rollout)
    buffer = ReplayBuffer(storage=LazyMemmapStorage(1_000, scratch_dir=path / "storage"))
    buffer.extend(reference.buffer.storage[: reference.num_steps].clone())
    buffer.storage.dumps(path / "storage")
    (path / "trajectories.json").write_text(json.dumps({"max_steps": 1_000, "format": 1}))
    with pytest.raises(StorageDamaged, match="a format-1 trajectory storage .* import its steps as a torchrl replay"):
        TrajectoryStorage.load(path)
    # What the message says works: the same steps, imported as a torchrl replay buffer.
    from torchrl_fusion.interop import read_replay_buffer

    imported = read_replay_buffer(path)
    assert imported.numel() == reference.num_steps


def test_score_files(tmp_path):
    """Before: a score file with one ``inf`` row trained an all-NaN intent model; ``nan``, ``inf``, ``1e400``, JSON
    ``true``, strings like ``"2.5"``, duplicate JSON keys and extra CSV fields were accepted; ``set_scores`` took NaN."""
    storage = TrajectoryStorage(1000)
    for seed in range(3):
        storage.extend(GridNavigationEnv(start=None, target=None, seed=seed).rollout(25))
    csv_file = tmp_path / "scores.csv"
    csv_file.write_text("episode_id,score\n0,1.5\n2,-1\n")
    storage.load_score_file(csv_file, name="user")
    assert storage.scores("user") == {0: 1.5, 2: -1.0}
    assert storage.sample_episodes(2, scored="user")["user"].shape[0] == 2
    json_file = tmp_path / "scores.json"
    json_file.write_text(json.dumps({"0": 1, "7": 2}))
    with pytest.raises(ValueError, match=r"unknown episode ids \[7\]"):
        storage.load_score_file(json_file)
    csv_file.write_text("episode_id,score\n0,1\n0,2\n")
    with pytest.raises(ValueError, match="row 2: duplicate episode id 0"):
        read_score_file(csv_file)
    csv_file.write_text("episode_id,score\n0,abc\n")
    with pytest.raises(ValueError, match="row 1: the score must be a finite number, got 'abc'"):
        read_score_file(csv_file)
    # Every malformed entry names its row or key; nothing non-finite, boolean, textual or duplicated gets through.
    for text, message in [
        ("episode_id,score\n0,1\n1,inf\n", "row 2: the score must be a finite number, got inf"),
        ("episode_id,score\n0,nan\n", "row 1: the score must be a finite number"),
        ("episode_id,score\n0,1e400\n", "row 1: the score must be a finite number"),
        ("episode_id,score\n0,1,7\n", "row 1: expected 2 fields"),
        ("episode_id,score\n0\n", "row 1: expected 2 fields"),
        ("episode_id,score\n1.5,1\n", "row 1: the episode id must be an integer, got '1.5'"),
    ]:
        csv_file.write_text(text)
        with pytest.raises(ValueError, match=message):
            read_score_file(csv_file)
    for text, message in [
        ('{"0": true}', "key '0': the score must be a number, got True"),
        ('{"0": "2.5"}', "key '0': the score must be a number, got '2.5'"),
        ('{"0": 1, "0": 2}', "duplicate key '0'"),
        ('{"0": NaN}', "key '0': the score must be a number, got 'NaN'"),
        ('{"0": Infinity}', "key '0': the score must be a number"),
        ('{"zero": 1}', "key 'zero': the episode id must be an integer"),
    ]:
        json_file.write_text(text)
        with pytest.raises(ValueError, match=message):
            read_score_file(json_file)
    with pytest.raises(ValueError, match="the score of episode 1 is nan; scores must be finite"):
        storage.set_scores([0, 1], [1.0, float("nan")])
    with pytest.raises(ValueError, match=r"unknown episode ids \[5\]"):
        storage.set_scores([5], [1.0])
    with pytest.raises(KeyError, match="no scores named 'missing'"):
        storage.scores("missing")


def test_a_reader_during_the_first_extend_deletes_nothing(tmp_path):
    """A reader (train_intent, the labelling app, calibration) that opens the run's storage while train_task is inside
    its first extend — memmaps written, nothing committed — must neither delete them nor read them as episodes."""
    from torchrl_fusion.pipeline import load_config
    from torchrl_fusion.pipeline.run import RunDirectory

    path = tmp_path / "run" / "trajectories"
    writer = TrajectoryStorage(10_000, path)  # the index commits 0 episodes
    writer.extend(GridNavigationEnv(start=None, target=None, seed=0).rollout(25))  # the first batch ...
    index = json.loads((path / "trajectories.json").read_text())
    (path / "trajectories.json").write_text(json.dumps({**index, "num_steps": 0, "num_episodes": 0}))  # ... uncommitted
    written = sorted(p.name for p in (path / "storage").iterdir())
    assert len(TrajectoryStorage.load(path)) == 0  # a reader of its own run's storage
    with pytest.raises(FileNotFoundError, match="no committed episode yet"):
        RunDirectory(load_config("quickstart", [f"run.dir={tmp_path / 'run'}"])).open_trajectories()
    assert sorted(p.name for p in (path / "storage").iterdir()) == written  # nothing deleted
    # The writer, holding its lock, removes what a killed first extend left.
    TrajectoryStorage.load(path, repair=True)
    assert not (path / "storage").exists()


def test_changed_committed_content_is_named_by_field_and_episodes(tmp_path):
    """Zeroed observations, a NaN or an action of 99 in a committed memmap (sizes unchanged) used to load as data:
    each extend's CRC-32s in the index name the file and the episodes whose content changed."""
    path = _stored(tmp_path)
    index = json.loads((path / "trajectories.json").read_text())
    assert [segment["episodes"] for segment in index["checksums"]] == [[i, i] for i in range(len(index["checksums"]))]
    for field, dtype, change in [
        ("observation", torch.float32, lambda values, row: values[row].zero_()),
        ("observation", torch.float32, lambda values, row: values[row].fill_(float("nan"))),
        ("action", torch.int64, lambda values, row: values[row].fill_(99)),
    ]:
        file = path / "storage" / f"{field}.memmap"
        good = file.read_bytes()
        values = torch.from_file(str(file), shared=True, size=len(good) // dtype.itemsize, dtype=dtype)
        row = index["checksums"][1]["steps"][0]  # the first step of episode 1
        width = values.numel() // index["max_steps"]
        change(values.view(index["max_steps"], width), row)
        with pytest.raises(ValueError, match=rf"damaged: {file} does not hold what was written for episodes 1–1"):
            TrajectoryStorage.load(path, writable=False)
        file.write_bytes(good)
    TrajectoryStorage.load(path)  # restored: loads
    # A storage written before the checksums (no "checksums" in its index) still loads, unverified.
    del index["checksums"]
    (path / "trajectories.json").write_text(json.dumps(index))
    assert len(TrajectoryStorage.load(path, writable=False)) == 3
