import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import torch
from torchrl.collectors import Collector

from torchrl_fusion.data import TrajectoryStorage
from torchrl_fusion.envs import GridNavigationEnv


def collect_into(storage, total_frames=400, seed=0):
    env_fn = lambda: GridNavigationEnv(batch_size=[4], start=None, target=None, seed=seed)  # noqa: E731
    collector = Collector(
        env_fn, None, frames_per_batch=40, total_frames=total_frames, trajs_per_batch=5, traj_format="cat"
    )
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
    with pytest.raises(
        ValueError, match=f"cannot sample {len(storage) + 1} episodes: {len(storage)} episodes are stored"
    ):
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


def test_resize_keeps_every_episode_and_score_and_finishes_a_swap_cut_by_a_kill(tmp_path):
    """``resize_trajectories``: the compact copy that results/ publishes (files sized to the steps) and a larger one
    to resume into hold the same ids, steps and scores; a kill between its two renames is finished by the next call."""
    import os

    from torchrl_fusion.data import resize_trajectories

    path = tmp_path / "trajectories"
    storage = TrajectoryStorage(10_000, path)
    collect_into(storage, total_frames=200)
    storage.set_scores(storage.episode_ids[:3], [0.0, 0.5, 1.0])
    before = storage.episodes(storage.episode_ids)
    compact = resize_trajectories(path)
    assert compact.max_steps == compact.num_steps == storage.num_steps
    assert (compact.episodes(compact.episode_ids) == before).all() and compact.scores() == storage.scores()
    assert (path / "storage" / "observation.memmap").stat().st_size == storage.num_steps * 4 * 4
    with pytest.raises(ValueError, match="more do not fit"):
        collect_into(compact, total_frames=200)
    grown = resize_trajectories(path, 5_000)
    collect_into(grown, total_frames=200, seed=1)  # room again: a finished run asked for more frames
    assert grown.max_steps == 5_000 and len(grown) > len(compact)
    assert (grown.episodes(compact.episode_ids) == before).all()
    # Killed after the first rename (the original moved aside), before the second (the checked copy put in place).
    staged = tmp_path / ".trajectories.resized"
    grown.copy(grown.num_steps, staged)
    os.rename(path, tmp_path / ".trajectories.previous")
    recovered = resize_trajectories(path)
    assert recovered.num_steps == grown.num_steps and recovered.max_steps == grown.num_steps
    assert not staged.exists() and not (tmp_path / ".trajectories.previous").exists()
    with pytest.raises(ValueError, match="cannot hold the"):
        recovered.copy(recovered.num_steps - 1)


def test_no_episode_ids_give_an_empty_padded_batch():
    """Selecting no episodes (e.g. a storage opened before its first episode was committed) is a ``[0, 0]`` batch with
    the stored fields and the mask, not a reduction error."""
    storage = TrajectoryStorage.load(
        Path(__file__).resolve().parents[1] / "results/grid/task/trajectories", writable=False
    )
    empty = storage.episodes([])
    assert empty.batch_size == torch.Size([0, 0])
    assert {"mask", "action", "observation"} <= set(empty.keys())
    assert storage.episodes(storage.episode_ids[:2]).shape[0] == 2
    assert TrajectoryStorage(100).episodes([]).batch_size == torch.Size([0, 0])  # an empty storage too
