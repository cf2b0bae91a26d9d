"""A trajectory storage rewritten with another capacity, checked step for step before it replaces the original."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import torch

from torchrl_fusion.data.storage_files import INFO_FILE
from torchrl_fusion.data.trajectories import TrajectoryStorage

__all__ = ["resize_trajectories"]


def resize_trajectories(path: str | os.PathLike, max_steps: int | None = None) -> TrajectoryStorage:
    """Rewrites the storage at ``path`` with capacity ``max_steps`` (default: its stored steps, the compact form in
    which ``results/`` publishes task runs' storages), and returns it opened.

    The copy is written beside it (``.<name>.resized``), checked step for step against the original, then swapped in
    by two renames; a process killed between them leaves the checked copy, which the next call puts in place. A
    storage that already has that capacity is left as it is.

    Examples:
        >>> import tempfile
        >>> from torchrl_fusion.envs import GridNavigationEnv
        >>> path = Path(tempfile.mkdtemp()) / "trajectories"
        >>> TrajectoryStorage(10_000, path).extend(GridNavigationEnv().rollout(25, break_when_any_done=True))
        tensor([0])
        >>> resized = resize_trajectories(path)
        >>> resized.max_steps == resized.num_steps, len(resized)
        (True, 1)
    """
    path = Path(path)
    staged, previous = path.with_name(f".{path.name}.resized"), path.with_name(f".{path.name}.previous")
    if not (path / INFO_FILE).exists() and (staged / INFO_FILE).exists():
        os.rename(staged, path)  # killed between the two renames below: the staged copy was checked already
        shutil.rmtree(previous, ignore_errors=True)
    storage = TrajectoryStorage.load(path, writable=False)
    max_steps = storage.num_steps if max_steps is None else int(max_steps)
    if max_steps == storage.max_steps:
        return TrajectoryStorage.load(path)
    shutil.rmtree(staged, ignore_errors=True)
    copy = storage.copy(max_steps, staged)
    n = storage.num_steps
    original, copied = storage.buffer.storage[:n], copy.buffer.storage[:n]
    if set(original.keys(True, True)) != set(copied.keys(True, True)) or not all(
        torch.equal(original.get(key), copied.get(key)) for key in original.keys(True, True)
    ):
        raise RuntimeError(f"the copy of {path} in {staged} differs from it; nothing was replaced.")
    if any(storage.scores(name) != copy.scores(name) for name in storage._scores if storage._scores[name]):
        raise RuntimeError(f"the scores of the copy of {path} in {staged} differ; nothing was replaced.")
    os.rename(path, previous)
    os.rename(staged, path)
    shutil.rmtree(previous)
    return TrajectoryStorage.load(path)
