"""Whole episodes in a TorchRL replay buffer, with the user's scores stored beside them."""
from __future__ import annotations

import csv
import json
import os
import warnings
from pathlib import Path

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import LazyMemmapStorage, LazyTensorStorage, ReplayBuffer

from torchrl_fusion._checks import check_finite_float

__all__ = ["TrajectoryStorage", "read_score_file"]

EPISODE_KEY = "episode_id"
STEP_KEY = "step"
_SCORES_FILE = "scores.json"
_INFO_FILE = "trajectories.json"


def _atomic_write_json(path: Path, payload) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    with open(tmp, "w") as f:
        json.dump(payload, f)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _episode_id(value, where: str, path: Path) -> int:
    text = str(value).strip() if value is not None else ""
    if isinstance(value, bool) or not text.lstrip("-").isdigit():
        raise ValueError(f"{path}: {where}: the episode id must be an integer, got {value!r}.")
    return int(text)


def _score(value, where: str, path: Path, *, from_text: bool) -> float:
    # JSON scores must be numbers (not true/false, not "2.5"); CSV fields are text and must parse as one.
    if isinstance(value, bool) or value is None or (not from_text and not isinstance(value, (int, float))):
        raise ValueError(f"{path}: {where}: the score must be a number, got {value!r}.")
    return check_finite_float(value, f"{path}: {where}: the score")


def read_score_file(path: str | os.PathLike) -> dict[int, float]:
    """Reads a user's scores: a CSV with columns ``episode_id,score`` or a JSON object ``{"<id>": score}``.

    Every entry is checked: an integer episode id, a finite number as the score (JSON: a number, not a string or a
    boolean), no duplicate id (JSON: no duplicate key), no extra or missing CSV field. A bad entry is a ``ValueError``
    naming the row (CSV, 1-based after the header) or the key (JSON).
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"score file {path} does not exist.")
    scores: dict[int, float] = {}

    def add(episode_id: int, score: float, where: str) -> None:
        if episode_id in scores:
            raise ValueError(f"{path}: {where}: duplicate episode id {episode_id}.")
        scores[episode_id] = score

    if path.suffix.lower() == ".json":
        def pairs(items):
            keys = [key for key, _ in items]
            duplicate = next((key for key in keys if keys.count(key) > 1), None)
            if duplicate is not None:
                raise ValueError(f"{path}: duplicate key {duplicate!r}.")
            return dict(items)

        try:
            payload = json.loads(path.read_text(), object_pairs_hook=pairs, parse_constant=lambda name: name)
        except json.JSONDecodeError as err:
            raise ValueError(f"{path}: not valid JSON ({err}).") from None
        if not isinstance(payload, dict):
            raise ValueError(f"{path}: expected a JSON object mapping episode ids to scores.")
        for key, value in payload.items():
            where = f"key {key!r}"
            add(_episode_id(key, where, path), _score(value, where, path, from_text=False), where)
    else:
        with open(path, newline="") as f:
            reader = csv.DictReader(f)
            if reader.fieldnames is None or not {"episode_id", "score"} <= set(reader.fieldnames):
                raise ValueError(f"{path}: the CSV header must name the columns 'episode_id' and 'score', got {reader.fieldnames}.")
            for row_number, row in enumerate(reader, start=1):
                where = f"row {row_number}"
                if row.get(None) is not None or None in row.values():
                    raise ValueError(f"{path}: {where}: expected {len(reader.fieldnames)} fields "
                                     f"({', '.join(reader.fieldnames)}), got {row.get(None) and 'more' or 'fewer'}.")
                add(_episode_id(row["episode_id"], where, path), _score(row["score"], where, path, from_text=True), where)
    return scores


class TrajectoryStorage:
    """Complete episodes in a torchrl ``ReplayBuffer``: memory-mapped on disk, or in memory.

    Steps are stored flat, each tagged with its ``"episode_id"`` and its ``"step"`` within the episode;
    episodes are only ever written whole. With a ``path``, every :meth:`extend` is followed by a
    (zero-copy) dump of the storage and the writer's cursor (memmaps and JSON, nothing pickled), so after a crash
    every completed episode is readable with :meth:`load`, from any process, without unpickling anything.

    Scores (from :class:`~torchrl_fusion.feedback.SimulatedHuman` or a user's file) are kept per
    episode id under a name (``"score"`` by default) in ``scores.json`` beside the steps.

    Args:
        max_steps (int): capacity in steps; the storage never overwrites (episode ids stay valid).
        path (str or Path, optional): a directory for a ``LazyMemmapStorage``; in memory
            (``LazyTensorStorage``) when omitted.

    Examples:
        >>> from torchrl_fusion.envs import GridNavigationEnv
        >>> storage = TrajectoryStorage(10_000)
        >>> storage.extend(GridNavigationEnv().rollout(25, break_when_any_done=True))
        tensor([0])
        >>> storage.sample_episodes(1)["mask"].shape
        torch.Size([1, 20])
    """

    def __init__(self, max_steps: int, path: str | os.PathLike | None = None, *, writable: bool = True) -> None:
        if int(max_steps) < 1:
            raise ValueError(f"max_steps must be >= 1, got {max_steps}.")
        self.max_steps = int(max_steps)
        self.path = Path(path) if path is not None else None
        self.writable = bool(writable)
        if self.path is not None:
            if self.writable:
                self.path.mkdir(parents=True, exist_ok=True)
                _atomic_write_json(self.path / _INFO_FILE, {"max_steps": self.max_steps, "format": 1})
            storage = LazyMemmapStorage(self.max_steps, scratch_dir=self.path / "storage")
        else:
            storage = LazyTensorStorage(self.max_steps)
        self.buffer = ReplayBuffer(storage=storage)
        self._starts = torch.zeros(0, dtype=torch.long)
        self._lengths = torch.zeros(0, dtype=torch.long)
        self._ids = torch.zeros(0, dtype=torch.long)
        self._scores: dict[str, dict[int, float]] = {}

    # -- persistence ----------------------------------------------------------------------------
    @classmethod
    def load(cls, path: str | os.PathLike, max_steps: int | None = None, *, writable: bool = True) -> TrajectoryStorage:
        """Opens a storage written by another process (or before a crash).

        ``writable=False`` (another run's storage, read through ``run.inherit``): nothing is ever written to ``path``;
        scores set on it stay in memory, and :meth:`extend` is an error.
        """
        path = Path(path)
        info = path / _INFO_FILE
        if not info.exists():
            raise FileNotFoundError(f"no trajectory storage at {path} (missing {info}).")
        if max_steps is None:
            max_steps = json.loads(info.read_text())["max_steps"]
        self = cls(max_steps, path, writable=writable)
        if (path / "storage" / "storage_metadata.json").exists():  # at least one extend completed
            # The storage (memmaps + JSON metadata) and the writer's cursor (JSON) only: ReplayBuffer.loads would also
            # unpickle prefetch.pkl, and a run directory is no place to run code from.
            # torchrl's storage loader calls TensorDict.load_memmap, which unpickles non-tensor fields ("other.pickle",
            # "pickle.pkl") when present. Stored trajectories are tensors only, so any pickle there is refused unread.
            pickles = sorted(p for p in (path / "storage").rglob("*") if p.suffix in (".pickle", ".pkl"))
            if pickles:
                raise ValueError(f"{pickles[0]} is a pickle inside the trajectory storage, which holds tensors only; "
                                 f"refused (loading it could run code).")
            self.buffer.storage.loads(path / "storage")
            if (path / "writer" / "metadata.json").exists():
                self.buffer.writer.loads(path / "writer")
        if len(self.buffer):
            stored = self.buffer.storage[: len(self.buffer)]
            self._rebuild_index(stored.get(EPISODE_KEY))
        scores = path / _SCORES_FILE
        if scores.exists():
            self._scores = {name: {int(k): float(v) for k, v in values.items()} for name, values in json.loads(scores.read_text()).items()}
        return self

    def _rebuild_index(self, episode_ids: torch.Tensor) -> None:
        change = torch.ones_like(episode_ids, dtype=torch.bool)
        change[1:] = episode_ids[1:] != episode_ids[:-1]
        starts = change.nonzero().squeeze(-1)
        ends = torch.cat([starts[1:], torch.tensor([episode_ids.numel()])])
        self._starts, self._lengths, self._ids = starts, ends - starts, episode_ids[starts].clone()

    def _persist(self) -> None:
        if self.path is None or not self.writable:
            return
        with warnings.catch_warnings():
            # After ``loads`` the storage has no "last cursor"; torchrl warns, but only its save hooks
            # (none here) use it — the stored length is written correctly.
            warnings.filterwarnings("ignore", message="last_cursor is None")
            # What load reads, nothing pickled (ReplayBuffer.dumps would add prefetch.pkl).
            self.buffer.storage.dumps(self.path / "storage")
            self.buffer.writer.dumps(self.path / "writer")
        _atomic_write_json(self.path / _SCORES_FILE, {n: {str(k): v for k, v in s.items()} for n, s in self._scores.items()})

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
            raise ValueError(f"expected flat [N] steps or padded [K, T] episodes, got batch size {tuple(episodes.batch_size)}.")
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
            raise ValueError(f"the trajectory storage at {self.path} was opened read-only (another run's); it takes no episodes.")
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
        offset = len(self.buffer)
        self.buffer.extend(flat)
        self._starts = torch.cat([self._starts, starts + offset])
        self._lengths = torch.cat([self._lengths, lengths])
        self._ids = torch.cat([self._ids, new_ids])
        self._persist()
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
        if self._ids.numel() == 0:
            raise ValueError(f"unknown episode ids {episode_ids[:5].tolist()} (the storage is empty).")
        position = torch.searchsorted(self._ids, episode_ids.contiguous())
        unknown = (position >= self._ids.numel()) | (self._ids[position.clamp_max(self._ids.numel() - 1)] != episode_ids)
        if unknown.any():
            raise ValueError(f"unknown episode ids {episode_ids[unknown][:5].tolist()} (the storage holds ids 0..{len(self) - 1}).")
        return position

    def episodes(self, episode_ids) -> TensorDict:
        """The given episodes as a zero-padded ``[K, T_max]`` TensorDict with ``"mask"`` and, if scored, ``"score"``."""
        episode_ids = torch.as_tensor(episode_ids, dtype=torch.long).reshape(-1).contiguous()
        position = self._positions(episode_ids)
        starts, lengths = self._starts[position], self._lengths[position]
        horizon = int(lengths.max())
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

    def sample_episodes(self, k: int, *, generator: torch.Generator | None = None, scored: str | None = None) -> TensorDict:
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
            raise ValueError(f"the score of episode {int(episode_ids[bad][0])} is {scores[bad][0].item()}; scores must be "
                             f"finite (leave an unscored episode out).")
        self._positions(episode_ids)  # raises on unknown ids
        table = self._scores.setdefault(name, {})
        for episode, score in zip(episode_ids.tolist(), scores.tolist()):
            table[episode] = score
        self._persist()

    def load_score_file(self, path: str | os.PathLike, name: str = "score") -> None:
        """Attaches the scores of a user's file (see :func:`read_score_file`); unknown ids are an error."""
        table = read_score_file(path)
        ids = torch.tensor(list(table), dtype=torch.long)
        known = torch.isin(ids, self._ids)
        if not known.all():
            raise ValueError(f"{path}: unknown episode ids {ids[~known][:5].tolist()} (the storage holds ids 0..{len(self) - 1}).")
        self.set_scores(ids, torch.tensor(list(table.values())), name)

    def scores(self, name: str = "score") -> dict[int, float]:
        if name not in self._scores:
            raise KeyError(f"no scores named {name!r}; stored score sets: {sorted(self._scores)}.")
        return dict(self._scores[name])
