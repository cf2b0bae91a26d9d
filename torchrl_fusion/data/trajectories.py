"""Whole episodes in a TorchRL replay buffer, with the user's scores stored beside them."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import LazyMemmapStorage, LazyTensorStorage, ReplayBuffer, TensorStorage

from torchrl_fusion._io import atomic_write_json as _atomic_write_json
from torchrl_fusion.data.integrity import _named_damage, check_committed, verify_checksums
from torchrl_fusion.data.score_files import ScoreFileError, _parse_scores, read_score_file
from torchrl_fusion.data.storage_files import (
    EPISODE_KEY,
    INFO_FILE,
    STEP_KEY,
    _count,
    _open_memmaps,
    _read_json,
    _segment_checksums,
)

__all__ = ["TrajectoryStorage"]


_SCORES_FILE = "scores.json"
_FORMAT = 2


class TrajectoryStorage:
    """Complete episodes in a torchrl ``ReplayBuffer``: memory-mapped on disk, or in memory.

    Steps are stored flat, each tagged with its ``"episode_id"`` and its ``"step"`` within the episode;
    episodes are only ever written whole. With a ``path``, the steps live in one memory-mapped file per field
    (``storage/<key>.memmap``, as ``LazyMemmapStorage`` lays them out) and ``trajectories.json``, the index, says how
    many steps and episodes are committed and each field's dtype and shape. Every :meth:`extend` writes the steps
    first and then replaces the index atomically, so whatever instant a process is killed, :meth:`load` finds every
    episode completed before the kill and ignores the torn one (the next :meth:`extend` overwrites it). Loading
    reads the index and the memmaps only — nothing is unpickled — and checks each file's size against the index and
    the stored episodes against their ids (a truncated or missing file is an error naming it, never zeros).

    Scores (from :class:`~torchrl_fusion.feedback.SimulatedHuman` or a user's file) are kept per
    episode id under a name (``"score"`` by default) in ``scores.json`` beside the steps (written atomically).

    Args:
        max_steps (int): capacity in steps; the storage never overwrites (episode ids stay valid).
        path (str or Path, optional): a directory for the memory-mapped storage; in memory
            (``LazyTensorStorage``) when omitted. It must not hold a storage with episodes already
            (open that one with :meth:`load`).
        writable (bool, optional): ``False`` writes nothing to ``path`` (see :meth:`load`). Defaults to ``True``.

    Examples:
        >>> from torchrl_fusion.envs import GridNavigationEnv
        >>> storage = TrajectoryStorage(10_000)
        >>> storage.extend(GridNavigationEnv().rollout(25, break_when_any_done=True))
        tensor([0])
        >>> storage.sample_episodes(1)["mask"].shape
        torch.Size([1, 20])
    """

    def __init__(self, max_steps: int, path: str | os.PathLike | None = None, *, writable: bool = True) -> None:
        if isinstance(max_steps, bool) or int(max_steps) < 1:
            raise ValueError(f"max_steps must be >= 1, got {max_steps}.")
        self.max_steps = int(max_steps)
        self.path = Path(path) if path is not None else None
        self.writable = bool(writable)
        self._fields: dict[str, dict] | None = None  # field -> {"dtype", "shape"}, fixed by the first extend
        self._starts = self._lengths = self._ids = torch.zeros(0, dtype=torch.long)
        self._scores: dict[str, dict[int, float]] = {}
        self._checksums: list[dict] = []  # per committed extend: its steps, episodes and each field's CRC-32
        if self.path is None:
            self.buffer = ReplayBuffer(storage=LazyTensorStorage(self.max_steps))
            return
        self.buffer = ReplayBuffer(storage=LazyMemmapStorage(self.max_steps, scratch_dir=self.path / "storage"))
        if self.writable:
            index = self.path / INFO_FILE
            if index.exists():
                committed = _read_json(index).get("num_episodes", 0)
                if committed:
                    raise FileExistsError(
                        f"{self.path} already holds a trajectory storage with {committed} episodes; "
                        f"open it with TrajectoryStorage.load (or delete it to start over)."
                    )
            self.path.mkdir(parents=True, exist_ok=True)
            # Leftovers of a first extend killed before its commit hold nothing committed.
            shutil.rmtree(self.path / "storage", ignore_errors=True)
            self._commit()

    # -- persistence ----------------------------------------------------------------------------
    @classmethod
    @_named_damage
    def load(
        cls, path: str | os.PathLike, max_steps: int | None = None, *, writable: bool = True, repair: bool = False
    ) -> TrajectoryStorage:
        """Opens a storage written by another process (or before a crash or a kill).

        Reads ``trajectories.json`` and the memmaps it lists, nothing else (no pickle); a missing or truncated file,
        an index that does not match the stored episodes, or scores of episodes that are not stored are errors
        naming the file. ``writable=False`` (another run's storage, read through ``run.inherit``): nothing is ever
        written to ``path``; scores set on it stay in memory, and :meth:`extend` is an error.

        ``repair=True`` is for the storage's writer only, holding its run's lock (``train_task``): the files of a
        first extend that was killed before its commit are then deleted. Without it nothing is deleted — a reader
        that opens the storage while its writer is inside its first extend must not remove the files being written.
        """
        path = Path(path)
        info = path / INFO_FILE
        if not info.exists():
            raise FileNotFoundError(f"no trajectory storage at {path} (missing {info}).")
        index = _read_json(info)
        if index.get("format") == 1:
            raise ValueError(
                f"{info}: a format-1 trajectory storage (torchrl's replay-buffer metadata, no index), which this "
                f"version does not open; import its steps as a torchrl replay buffer (task.episodes={{format: "
                f"replay_buffer, path: {path}}}) or collect the episodes again with train_task."
            )
        if index.get("format") != _FORMAT:
            raise ValueError(
                f"{info}: unknown trajectory storage format {index.get('format')!r} (this version reads {_FORMAT})."
            )
        stored_max = _count(index, "max_steps", info, minimum=1)
        if max_steps is not None and int(max_steps) != stored_max:
            raise ValueError(
                f"{path} was created with max_steps={stored_max}, not {max_steps}; its files have that capacity."
            )
        num_steps, num_episodes = _count(index, "num_steps", info), _count(index, "num_episodes", info)
        self = cls.__new__(cls)
        self.max_steps, self.path, self.writable = stored_max, path, bool(writable)
        self._starts = self._lengths = self._ids = torch.zeros(0, dtype=torch.long)
        self._scores = {}
        self._fields = index.get("fields")
        self._checksums = index.get("checksums", [])
        if num_steps == 0:
            if self.writable and repair:  # a first extend killed before its commit left nothing committed
                shutil.rmtree(path / "storage", ignore_errors=True)
            self._fields = None
            self.buffer = ReplayBuffer(storage=LazyMemmapStorage(stored_max, scratch_dir=path / "storage"))
        else:
            steps = _open_memmaps(path / "storage", self._fields, stored_max, info)
            storage = TensorStorage(steps)
            # Only the committed steps count; what lies beyond them is a torn extend, overwritten by the next one.
            storage.load_state_dict({"_storage": {}, "initialized": True, "_len": num_steps})
            self.buffer = ReplayBuffer(storage=storage)
            self.buffer.writer.load_state_dict({"_cursor": num_steps, "_write_count": num_steps})
            self._rebuild_index(steps.get(EPISODE_KEY)[:num_steps].clone())
            check_committed(steps, self._starts, self._lengths, self._ids, num_episodes, path / "storage")
            verify_checksums(steps, self._checksums, self._fields, num_steps, info)
        scores = path / _SCORES_FILE
        if scores.exists():
            self._scores = _parse_scores(_read_json(scores), scores, self._ids)
        return self

    def _rebuild_index(self, episode_ids: torch.Tensor) -> None:
        change = torch.ones_like(episode_ids, dtype=torch.bool)
        change[1:] = episode_ids[1:] != episode_ids[:-1]
        starts = change.nonzero().squeeze(-1)
        ends = torch.cat([starts[1:], torch.tensor([episode_ids.numel()])])
        self._starts, self._lengths, self._ids = starts, ends - starts, episode_ids[starts].clone()

    def _commit(self) -> None:
        """Replaces the index atomically: the one write that makes an extend durable."""
        if self.path is None or not self.writable:
            return
        _atomic_write_json(
            self.path / INFO_FILE,
            {
                "format": _FORMAT,
                "max_steps": self.max_steps,
                "num_steps": self.num_steps,
                "num_episodes": len(self),
                "fields": self._fields,
                "checksums": self._checksums,
            },
        )

    def _persist_scores(self) -> None:
        if self.path is None or not self.writable:
            return
        _atomic_write_json(
            self.path / _SCORES_FILE, {n: {str(k): v for k, v in s.items()} for n, s in self._scores.items()}
        )

    # -- writing --------------------------------------------------------------------------------
    @staticmethod
    def _flatten_episodes(episodes: TensorDictBase) -> tuple[TensorDictBase, torch.Tensor]:
        """Flat steps and per-episode lengths from a flat (collector ``"cat"``) or padded ``[K, T]`` batch."""
        if episodes.ndim == 2:
            mask = episodes.get("mask", None)
            if mask is None:
                mask = episodes.get(("collector", "mask"), None)
            if mask is None:
                mask = torch.ones(episodes.shape, dtype=torch.bool)
            mask = mask.reshape(episodes.shape)
            lengths = mask.sum(-1)
            flat = episodes[mask]
            flat = flat.exclude("mask", ("collector", "mask"))
            return flat, lengths
        if episodes.ndim != 1:
            raise ValueError(
                f"expected flat [N] steps or padded [K, T] episodes, got batch size {tuple(episodes.batch_size)}."
            )
        done = episodes.get(("next", "done")).reshape(-1)
        ends = done.nonzero().squeeze(-1)
        starts = torch.cat([torch.tensor([0]), ends[:-1] + 1]) if ends.numel() else ends
        return episodes, ends - starts + 1

    def extend(self, episodes: TensorDictBase) -> torch.Tensor:
        """Appends complete episodes and returns their new ids.

        Accepts the flat layout of a torchrl ``Collector(..., trajs_per_batch=k, traj_format="cat")``
        (episodes contiguous, each closed by ``("next", "done")``), or padded ``[K, T]`` episodes with a
        ``"mask"`` (or ``("collector", "mask")``), e.g. an ``env.rollout``.
        """
        if not self.writable:
            raise ValueError(
                f"the trajectory storage at {self.path} was opened read-only (another run's); it takes no episodes."
            )
        flat, lengths = self._flatten_episodes(episodes)
        if flat.batch_size.numel() == 0:
            return torch.zeros(0, dtype=torch.long)
        done = flat.get(("next", "done")).reshape(-1)
        ends = lengths.cumsum(0) - 1
        if lengths.sum() != flat.shape[0] or not done[ends].all() or (lengths < 1).any():
            raise ValueError(
                "extend takes complete episodes only: every episode must end with ('next', 'done') = True "
                f"(got {flat.shape[0]} steps, {int(done.sum())} done flags, lengths {lengths.tolist()[:10]})."
            )
        if len(self.buffer) + flat.shape[0] > self.max_steps:
            raise ValueError(
                f"the storage holds {len(self.buffer)} of {self.max_steps} steps; {flat.shape[0]} more do not fit "
                f"(it never overwrites, so that episode ids stay valid)."
            )
        first_id = int(self._ids[-1]) + 1 if self._ids.numel() else 0
        new_ids = torch.arange(first_id, first_id + lengths.numel())
        flat = flat.exclude(("collector", "traj_ids"), ("collector", "mask")).clone()
        flat.set(EPISODE_KEY, new_ids.repeat_interleave(lengths))
        starts = ends - lengths + 1
        flat.set(STEP_KEY, torch.arange(flat.shape[0]) - starts.repeat_interleave(lengths))
        fields = {
            "/".join((key,) if isinstance(key, str) else key): {
                "dtype": str(value.dtype),
                "shape": list(value.shape[1:]),
            }
            for key, value in flat.items(include_nested=True, leaves_only=True)
        }
        if self._fields is not None and fields != self._fields:
            missing, extra = sorted(set(self._fields) - set(fields)), sorted(set(fields) - set(self._fields))
            changed = sorted(k for k in set(fields) & set(self._fields) if fields[k] != self._fields[k])
            raise ValueError(
                f"these episodes do not have the stored fields: missing {missing}, extra {extra}, another "
                f"dtype or shape {[(k, fields[k], self._fields[k]) for k in changed][:3]}."
            )
        flat = flat.select(*(tuple(k.split("/")) for k in fields))  # leaves only: no empty sub-tensordicts
        offset = len(self.buffer)
        self.buffer.extend(flat)  # the steps first (a kill here leaves a torn tail beyond the committed steps) ...
        self._fields = fields
        self._starts = torch.cat([self._starts, starts + offset])
        self._lengths = torch.cat([self._lengths, lengths])
        self._ids = torch.cat([self._ids, new_ids])
        if self.path is not None:  # what load verifies; the cost follows what this extend wrote
            self._checksums = [
                *self._checksums,
                {
                    "steps": [offset, offset + flat.shape[0]],
                    "episodes": [int(new_ids[0]), int(new_ids[-1])],
                    "fields": _segment_checksums(flat, fields),
                },
            ]
        self._commit()  # ... then the index that commits them
        return new_ids

    # -- reading --------------------------------------------------------------------------------
    def __len__(self) -> int:
        return int(self._ids.numel())

    @property
    def num_steps(self) -> int:
        return len(self.buffer)

    @property
    def episode_ids(self) -> torch.Tensor:
        return self._ids.clone()

    @property
    def episode_lengths(self) -> torch.Tensor:
        return self._lengths.clone()

    def _positions(self, episode_ids: torch.Tensor) -> torch.Tensor:
        if episode_ids.numel() == 0:  # no ids select nothing, in any storage (an empty one included)
            return torch.zeros(0, dtype=torch.long)
        if self._ids.numel() == 0:
            raise ValueError(f"unknown episode ids {episode_ids[:5].tolist()} (the storage is empty).")
        position = torch.searchsorted(self._ids, episode_ids.contiguous())
        unknown = (position >= self._ids.numel()) | (
            self._ids[position.clamp_max(self._ids.numel() - 1)] != episode_ids
        )
        if unknown.any():
            raise ValueError(
                f"unknown episode ids {episode_ids[unknown][:5].tolist()} (the storage holds ids 0..{len(self) - 1})."
            )
        return position

    def episodes(self, episode_ids) -> TensorDict:
        """The given episodes as a zero-padded ``[K, T_max]`` TensorDict with ``"mask"`` and, if scored, ``"score"``
        (no ids: a ``[0, 0]`` TensorDict with the stored fields)."""
        episode_ids = torch.as_tensor(episode_ids, dtype=torch.long).reshape(-1).contiguous()
        position = self._positions(episode_ids)
        starts, lengths = self._starts[position], self._lengths[position]
        if not lengths.numel() and not getattr(self.buffer.storage, "initialized", True):  # nothing ever stored
            return TensorDict({"mask": torch.zeros(0, 0, dtype=torch.bool)}, batch_size=[0, 0])
        horizon = int(lengths.max()) if lengths.numel() else 0
        offsets = torch.arange(horizon)
        mask = offsets < lengths.unsqueeze(-1)
        index = starts.unsqueeze(-1) + offsets.clamp_max(lengths.unsqueeze(-1) - 1)
        steps = self.buffer.storage[index.reshape(-1)].reshape(len(episode_ids), horizon)
        padded = torch.zeros_like(steps.to_tensordict() if hasattr(steps, "to_tensordict") else steps)
        padded[mask] = steps[mask]
        padded.set("mask", mask)
        for name, scores in self._scores.items():
            if all(int(i) in scores for i in episode_ids):
                values = torch.tensor([scores[int(i)] for i in episode_ids])
                padded.set(name, values.unsqueeze(-1).expand(len(episode_ids), horizon).clone())
        return padded

    def sample_episodes(
        self, k: int, *, generator: torch.Generator | None = None, scored: str | None = None
    ) -> TensorDict:
        """``k`` distinct episodes drawn uniformly without replacement (seeded by ``generator``), padded.

        Args:
            k (int): how many episodes.
            generator (torch.Generator, optional): for reproducible draws.
            scored (str, optional): draw only among the episodes with a score of this name.
        """
        pool = self._ids if scored is None else torch.tensor(sorted(self.scores(scored)), dtype=torch.long)
        if k < 1 or k > pool.numel():
            where = "stored" if scored is None else f"with a {scored!r} score"
            raise ValueError(f"cannot sample {k} episodes: {pool.numel()} episodes are {where}.")
        chosen = pool[torch.randperm(pool.numel(), generator=generator)[:k]]
        return self.episodes(chosen)

    # -- scores ---------------------------------------------------------------------------------
    def set_scores(self, episode_ids, scores, name: str = "score") -> None:
        """Attaches one finite score per episode id under ``name`` (persisted beside the steps)."""
        episode_ids = torch.as_tensor(episode_ids, dtype=torch.long).reshape(-1)
        scores = torch.as_tensor(scores, dtype=torch.float32).reshape(-1)
        if episode_ids.numel() != scores.numel():
            raise ValueError(f"{episode_ids.numel()} episode ids but {scores.numel()} scores.")
        bad = ~torch.isfinite(scores)
        if bad.any():
            raise ValueError(
                f"the score of episode {int(episode_ids[bad][0])} is {scores[bad][0].item()}; scores must be "
                f"finite (leave an unscored episode out)."
            )
        self._positions(episode_ids)  # raises on unknown ids
        table = self._scores.setdefault(name, {})
        for episode, score in zip(episode_ids.tolist(), scores.tolist()):
            table[episode] = score
        self._persist_scores()

    def load_score_file(self, path: str | os.PathLike, name: str = "score") -> None:
        """Attaches the scores of a user's file (see :func:`read_score_file`); unknown ids are an error."""
        table = read_score_file(path)
        ids = torch.tensor(list(table), dtype=torch.long)
        known = torch.isin(ids, self._ids)
        if not known.all():
            raise ScoreFileError(
                f"{path}: unknown episode ids {ids[~known][:5].tolist()} (the storage holds ids 0..{len(self) - 1})."
            )
        self.set_scores(ids, torch.tensor(list(table.values())), name)

    @property
    def score_names(self) -> list[str]:
        """The names of the stored score sets (``scores(name)`` reads one)."""
        return sorted(name for name, table in self._scores.items() if table)

    def scores(self, name: str = "score") -> dict[int, float]:
        if name not in self._scores:
            raise KeyError(f"no scores named {name!r}; stored score sets: {sorted(self._scores)}.")
        return dict(self._scores[name])

    def copy(self, max_steps: int, path: str | os.PathLike | None = None) -> TrajectoryStorage:
        """The same episodes (ids, steps and scores) in a new storage of capacity ``max_steps`` at ``path``.

        ``max_steps = storage.num_steps`` gives the compact copy that :func:`resize_trajectories` publishes (files
        sized to the steps, not to a capacity mostly unused); a larger one makes room for more episodes.
        """
        if max_steps < self.num_steps:
            raise ValueError(f"max_steps={max_steps} cannot hold the {self.num_steps} stored steps.")
        copy = TrajectoryStorage(max_steps, path)
        if self.num_steps:
            copy.extend(self.buffer.storage[: self.num_steps].exclude(EPISODE_KEY, STEP_KEY))
        for name, scores in self._scores.items():
            if scores:
                copy.set_scores(list(scores), list(scores.values()), name)
        return copy
