"""torchrl replay buffers in and out: read a ``ReplayBuffer.dumps`` directory without unpickling, and hand the stored
episodes to other tools as a replay buffer that samples slices of episodes."""

from __future__ import annotations

import os
from pathlib import Path

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.data.replay_buffers.samplers import SliceSampler

from torchrl_fusion.data import TrajectoryStorage
from torchrl_fusion.data.storage_files import _open_memmaps, _read_json, torchrl_memmap_fields
from torchrl_fusion.interop.episodes import SCORE_KEY

__all__ = ["read_replay_buffer", "export_replay_buffer"]

_TRAJECTORY_KEYS = (("collector", "traj_ids"), "episode", "episode_id", "traj_ids")


def _chronological(steps: TensorDictBase, root: Path) -> TensorDictBase:
    """A full circular buffer's steps from the oldest to the newest (its writer's cursor marks the oldest)."""
    writer = root.parent / "writer" / "metadata.json"
    if not writer.exists():
        return steps
    meta = _read_json(writer)
    cursor, count = int(meta.get("cursor", 0)), int(meta.get("write_count", 0))
    if count > steps.shape[0] and 0 < cursor < steps.shape[0]:
        return torch.cat([steps[cursor:], steps[:cursor]])
    return steps


def _by_trajectory(steps: TensorDictBase, key: NestedKey) -> TensorDictBase:
    """Steps regrouped so that each trajectory's steps are contiguous, in their stored order (a batched collector's
    output interleaves its sub-environments' trajectories)."""
    ids = steps.get(key).reshape(-1)
    order = torch.sort(ids, stable=True).indices
    steps = steps[order]
    done = steps.get(("next", "done"), steps.get(("next", "terminated"), None))
    if done is None:
        return steps  # no done flag: to_stored_steps names what is missing
    # A trajectory that never ends (still running when the buffer was saved) would run into the next one.
    ids, done = ids[order], done.reshape(-1).bool()
    last = torch.ones_like(done)
    last[:-1] = ids[1:] != ids[:-1]
    unfinished = last & ~done
    if unfinished.any():
        keep = ~torch.isin(ids, ids[unfinished])
        print(f"[import] left out {int((~keep).sum())} steps of {int(unfinished.sum())} trajectories without an end.")
        steps = steps[keep]
    return steps


def read_replay_buffer(path: str | os.PathLike, *, traj_key: NestedKey | None = None) -> TensorDict:
    """The steps of a torchrl replay buffer saved with ``ReplayBuffer.dumps(path)``, read without unpickling.

    Only tensors are read — the storage's ``meta.json`` files and its ``.memmap`` files; a storage holding anything
    else (non-tensor data, a tensorclass, a storage that is not a ``TensorStorage``) is refused with an error naming
    it, and the ``.pkl`` files ``dumps`` writes beside the storage (its prefetch setting) are never opened. A full
    circular buffer is read from its oldest step. When the steps carry a trajectory id (``traj_key``, or the first of
    ``("collector", "traj_ids")``, ``"episode"``, ``"episode_id"``, ``"traj_ids"`` present), each trajectory's steps
    are put together and trajectories without an end are left out.

    Args:
        path (path): the directory given to ``dumps``.
        traj_key (NestedKey, optional): the per-step trajectory id.

    Examples:
        >>> import tempfile
        >>> from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
        >>> from torchrl_fusion.testing import LineWorldEnv
        >>> buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(100))
        >>> _ = buffer.extend(LineWorldEnv().rollout(20, break_when_any_done=False))
        >>> path = tempfile.mkdtemp()
        >>> buffer.dumps(path)
        >>> read_replay_buffer(path).shape
        torch.Size([20])
    """
    root = Path(path) / "storage"
    if not (root / "storage_metadata.json").exists():
        raise FileNotFoundError(
            f"{path} is not a torchrl replay buffer saved with ReplayBuffer.dumps (no {root / 'storage_metadata.json'})."
        )
    metadata = _read_json(root / "storage_metadata.json")
    if metadata.get("is_pytree", False) or not (root / "meta.json").exists():
        raise ValueError(
            f"{path}: the buffer's storage is not a TensorDict of tensors (is_pytree or no {root / 'meta.json'}); "
            f"save the episodes in a TensorDictReplayBuffer with a LazyTensorStorage or LazyMemmapStorage."
        )
    foreign = sorted(
        str(p.relative_to(root)) for p in root.rglob("*") if p.is_file() and p.suffix not in (".memmap", ".json")
    )
    if foreign:
        raise ValueError(
            f"{root} holds {foreign[:3]}: not tensors in memmaps; they are not read (nothing is unpickled)."
        )
    fields, capacity = torchrl_memmap_fields(root)
    length = metadata.get("len")
    if isinstance(length, bool) or not isinstance(length, int) or not 0 <= length <= capacity:
        raise ValueError(
            f"{root / 'storage_metadata.json'}: 'len' must be an integer in 0..{capacity}, got {length!r}."
        )
    if length == 0:
        raise ValueError(f"{path}: the replay buffer is empty.")
    steps = _open_memmaps(root, fields, capacity, root / "meta.json")[:length].clone()
    steps = _chronological(steps, root)
    if traj_key is None:
        traj_key = next((k for k in _TRAJECTORY_KEYS if k in steps.keys(True, True)), None)
    elif traj_key not in steps.keys(True, True):
        raise KeyError(f"{path}: no trajectory id {traj_key!r}; the steps hold {sorted(fields)[:20]}.")
    return _by_trajectory(steps, traj_key) if traj_key is not None else steps


def export_replay_buffer(
    storage: TrajectoryStorage,
    path: str | os.PathLike | None = None,
    *,
    slice_len: int = 32,
    batch_size: int = 256,
    score_name: str = "score",
) -> TensorDictReplayBuffer:
    """The stored episodes in a torchrl ``TensorDictReplayBuffer`` whose ``SliceSampler`` draws slices of episodes
    (``"episode_id"`` is the trajectory key), e.g. for an offline-RL loss or a sequence model.

    Scores under ``score_name``, when every episode has one, go with each step as ``"score"``. With a ``path`` the
    buffer is saved there with ``dumps`` (memory-mapped tensors and JSON) (read back with
    :func:`read_replay_buffer` or torchrl's ``loads``).

    Args:
        storage (TrajectoryStorage): the episodes.
        path (path, optional): where to save the buffer.
        slice_len (int, optional): steps per sampled slice. Defaults to 32.
        batch_size (int, optional): steps per sample. Defaults to 256.
        score_name (str, optional): the score set to export. Defaults to ``"score"``.
    """
    if not len(storage):
        raise ValueError("the trajectory storage holds no episodes to export.")
    steps = storage.buffer.storage[: storage.num_steps]
    steps = steps.to_tensordict() if hasattr(steps, "to_tensordict") else steps.clone()
    try:
        scored = storage.scores(score_name)
    except KeyError:
        scored = {}
    if len(scored) == len(storage):
        table = torch.tensor([scored[int(i)] for i in storage.episode_ids])
        steps.set(SCORE_KEY, table[steps.get("episode_id")].unsqueeze(-1))
    buffer = TensorDictReplayBuffer(
        storage=LazyTensorStorage(steps.shape[0]),  # dumps writes it as memmaps
        sampler=SliceSampler(slice_len=min(slice_len, batch_size), traj_key="episode_id", strict_length=False),
        batch_size=batch_size,
    )
    buffer.extend(steps)
    if path is not None:
        buffer.dumps(path)
    return buffer
