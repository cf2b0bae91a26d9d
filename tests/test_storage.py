import json
import os
import signal
import subprocess
import sys
import textwrap

import pytest
import torch
from torchrl.collectors import Collector

from torchrl_fusion.data import TrajectoryStorage, read_score_file
from torchrl_fusion.envs import GridNavigationEnv


def collect_into(storage, total_frames=400, seed=0):
    env_fn = lambda: GridNavigationEnv(batch_size=[4], start=None, target=None, seed=seed)  # noqa: E731
    collector = Collector(env_fn, None, frames_per_batch=40, total_frames=total_frames, trajs_per_batch=5, traj_format="cat")
    try:
        for episodes in collector:
            storage.extend(episodes)
    finally:
        collector.shutdown()


def test_collector_fills_complete_episodes():
    torch.manual_seed(0)
    storage = TrajectoryStorage(10_000)
    collect_into(storage)
    assert len(storage) >= 15
    data = storage.episodes(storage.episode_ids)
    lengths = data["mask"].sum(-1)
    torch.testing.assert_close(lengths, storage.episode_lengths)
    last = data["next", "done"].squeeze(-1).gather(-1, (lengths - 1).unsqueeze(-1))
    assert last.all()  # every stored episode ends with done ...
    assert (data["next", "done"].squeeze(-1) & data["mask"]).sum(-1).eq(1).all()  # ... and only there
    assert (data["step"][data["mask"]] == torch.arange(data.shape[1]).expand(data.shape)[data["mask"]]).all()
    assert (data["pixels"][~data["mask"]] == 0).all()  # zero padding


def test_sampling_is_seeded_and_without_replacement():
    torch.manual_seed(0)
    storage = TrajectoryStorage(10_000)
    collect_into(storage)
    a = storage.sample_episodes(10, generator=torch.Generator().manual_seed(1))
    b = storage.sample_episodes(10, generator=torch.Generator().manual_seed(1))
    assert (a == b).all()
    ids = a["episode_id"][:, 0]
    assert ids.unique().numel() == 10
    with pytest.raises(ValueError, match=f"cannot sample {len(storage) + 1} episodes: {len(storage)} episodes are stored"):
        storage.sample_episodes(len(storage) + 1)


def test_only_complete_episodes_are_accepted():
    storage = TrajectoryStorage(1000)
    partial = GridNavigationEnv().rollout(5, break_when_any_done=False)  # 5 steps, not done
    with pytest.raises(ValueError, match="complete episodes only"):
        storage.extend(partial)
    with pytest.raises(ValueError, match="do not fit"):
        TrajectoryStorage(10).extend(GridNavigationEnv().rollout(25))


def test_disk_round_trip_in_a_fresh_process(tmp_path):
    torch.manual_seed(0)
    storage = TrajectoryStorage(10_000, tmp_path / "store")
    collect_into(storage)
    storage.set_scores(storage.episode_ids, torch.arange(len(storage)).float() * 0.5)
    expected = storage.sample_episodes(6, generator=torch.Generator().manual_seed(2))
    torch.save(expected.to_dict(), tmp_path / "expected.pt")
    script = textwrap.dedent(
        f"""
        import torch
        from tensordict import TensorDict
        from torchrl_fusion.data import TrajectoryStorage
        storage = TrajectoryStorage.load({str(tmp_path / "store")!r})
        got = storage.sample_episodes(6, generator=torch.Generator().manual_seed(2))
        expected = TensorDict(torch.load({str(tmp_path / "expected.pt")!r}), batch_size=got.batch_size)
        assert (got == expected).all(), "samples differ"
        assert torch.equal(got["score"], expected["score"])
        print("ok", len(storage))
        """
    )
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip().splitlines()[-1] == f"ok {len(storage)}"


def test_completed_episodes_survive_a_crash(tmp_path):
    path = tmp_path / "store"
    script = textwrap.dedent(
        f"""
        import os, signal, torch
        from torchrl_fusion.data import TrajectoryStorage
        from torchrl_fusion.envs import GridNavigationEnv
        storage = TrajectoryStorage(10_000, {str(path)!r})
        for seed in range(3):
            storage.extend(GridNavigationEnv(start=None, target=None, seed=seed).rollout(25))
        print(len(storage), flush=True)
        os.kill(os.getpid(), signal.SIGKILL)
        """
    )
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert result.returncode == -signal.SIGKILL
    assert result.stdout.strip().splitlines()[-1] == "3"
    storage = TrajectoryStorage.load(path)
    assert len(storage) == 3 and storage.episode_ids.tolist() == [0, 1, 2]
    assert storage.episodes([2])["mask"].any()


def test_score_files(tmp_path):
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
    for text, message in [("episode_id,score\n0,1\n1,inf\n", "row 2: the score must be a finite number, got inf"),
                          ("episode_id,score\n0,nan\n", "row 1: the score must be a finite number"),
                          ("episode_id,score\n0,1e400\n", "row 1: the score must be a finite number"),
                          ("episode_id,score\n0,1,7\n", "row 1: expected 2 fields"),
                          ("episode_id,score\n0\n", "row 1: expected 2 fields"),
                          ("episode_id,score\n1.5,1\n", "row 1: the episode id must be an integer, got '1.5'")]:
        csv_file.write_text(text)
        with pytest.raises(ValueError, match=message):
            read_score_file(csv_file)
    for text, message in [('{"0": true}', "key '0': the score must be a number, got True"),
                          ('{"0": "2.5"}', "key '0': the score must be a number, got '2.5'"),
                          ('{"0": 1, "0": 2}', "duplicate key '0'"),
                          ('{"0": NaN}', "key '0': the score must be a number, got 'NaN'"),
                          ('{"0": Infinity}', "key '0': the score must be a number"),
                          ('{"zero": 1}', "key 'zero': the episode id must be an integer")]:
        json_file.write_text(text)
        with pytest.raises(ValueError, match=message):
            read_score_file(json_file)
    with pytest.raises(ValueError, match="the score of episode 1 is nan; scores must be finite"):
        storage.set_scores([0, 1], [1.0, float("nan")])
    with pytest.raises(ValueError, match=r"unknown episode ids \[5\]"):
        storage.set_scores([5], [1.0])
    with pytest.raises(KeyError, match="no scores named 'missing'"):
        storage.scores("missing")


class _Payload:
    """Unpickling this runs code: it creates the file named by ``marker``."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def test_nothing_is_unpickled_from_a_run_directory(tmp_path):
    """A payload planted in a checkpoint or beside the stored trajectories is refused or ignored, never executed."""
    import pickle

    from torchrl_fusion.pipeline import load_config
    from torchrl_fusion.pipeline.run import RunDirectory

    marker = tmp_path / "executed"
    storage = TrajectoryStorage(1000, tmp_path / "run" / "trajectories")
    storage.extend(GridNavigationEnv().rollout(25, break_when_any_done=True))
    (tmp_path / "run" / "trajectories" / "prefetch.pkl").write_bytes(pickle.dumps(_Payload(marker)))
    assert len(TrajectoryStorage.load(tmp_path / "run" / "trajectories")) == 1
    assert not marker.exists(), "loading the trajectory storage unpickled prefetch.pkl"
    assert not (tmp_path / "run" / "trajectories" / "buffer_metadata.json").exists()  # only storage/ and writer/ written
    planted = tmp_path / "run" / "trajectories" / "storage" / "next" / "other.pickle"  # tensordict would unpickle it
    planted.write_bytes(pickle.dumps(_Payload(marker)))
    with pytest.raises(ValueError, match="is a pickle inside the trajectory storage, which holds tensors only; refused"):
        TrajectoryStorage.load(tmp_path / "run" / "trajectories")
    assert not marker.exists()
    planted.unlink()
    config = load_config("quickstart", [f"run.dir={tmp_path / 'run'}"])
    run = RunDirectory(config)
    torch.save({"stage": "task", "state": _Payload(marker)}, tmp_path / "run" / "checkpoints" / "task.pt")
    with pytest.raises(ValueError, match="is not a readable torchrl_fusion checkpoint"):
        run.load_checkpoint("task")
    assert not marker.exists(), "loading a checkpoint ran code"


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
    child = load_config("quickstart", [f"run.dir={tmp_path / 'child'}", f"run.inherit=[{parent}]", "intent.episodes=8",
                                       "intent.updates=2"])
    run = RunDirectory(child)
    with run.lock("intent"):
        with pytest.raises(RuntimeError, match=rf"{tmp_path / 'child'} is in use by pid {os.getpid()} \(stage 'intent'\)"):
            train_intent(child)
    assert train_intent(child)["labelled_episodes"] == 8  # the lock is released
    assert (parent / "trajectories" / "scores.json").read_bytes() == scores_before
    with pytest.raises(ValueError, match="opened read-only"):
        run.open_trajectories().extend(GridNavigationEnv().rollout(25, break_when_any_done=True))
