"""Scores given by people, per annotator, written atomically as they are given."""

from __future__ import annotations

import contextlib
import fcntl
import json
import math
import threading
from pathlib import Path

import torch

from torchrl_fusion._io import atomic_write_json

__all__ = ["LabelStore", "labelling_queue"]

LABELS_FILE, SCORES_FILE = "labels.json", "scores.json"


def labelling_queue(episode_ids: torch.Tensor, count: int, seed: int) -> list[int]:
    """The first ``count`` of ``episode_ids`` in the order the intent stage draws them (``intent.seed``): the episodes
    a person scores first are those the intent model is trained on first.

    Examples:
        >>> labelling_queue(torch.arange(10), 3, seed=0) == labelling_queue(torch.arange(10), 3, seed=0)
        True
    """
    if not 1 <= count <= episode_ids.numel():
        raise ValueError(f"cannot queue {count} episodes: the storage holds {episode_ids.numel()}.")
    order = torch.randperm(episode_ids.numel(), generator=torch.Generator().manual_seed(seed))
    return episode_ids[order[:count]].tolist()


class LabelStore:
    """Every annotator's scores (or skips) by episode id, in ``<directory>/labels.json``, and their mean per episode
    in ``<directory>/scores.json`` — the file ``intent.score_file`` reads.

    Each :meth:`record` reads the files, changes one entry and replaces both atomically while holding a lock on the
    directory (``fcntl.flock``, and a thread lock for one server's concurrent requests), so that two browser tabs, two
    annotators or a restart never lose a score.

    Args:
        directory (path): where the two files live (created if missing).
        queue (list of int): the episode ids that may be scored.
        score_range (tuple of float): the allowed scores, inclusive.
        binary (bool): scores are 0 (bad) or 1 (good) only.
    """

    def __init__(self, directory, queue: list[int], score_range: tuple[float, float], binary: bool = False) -> None:
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)
        self.queue, self.binary = list(queue), bool(binary)
        self.low, self.high = (0.0, 1.0) if binary else (float(score_range[0]), float(score_range[1]))
        self._known = set(self.queue)
        self._thread_lock = threading.Lock()

    @contextlib.contextmanager
    def _locked(self):
        with self._thread_lock, open(self.directory / ".labels.lock", "a") as handle:
            fcntl.flock(handle, fcntl.LOCK_EX)
            try:
                yield
            finally:
                fcntl.flock(handle, fcntl.LOCK_UN)

    def labels(self) -> dict[str, dict[int, float | None]]:
        """``{annotator: {episode id: score, or None for a skip}}``."""
        path = self.directory / LABELS_FILE
        if not path.exists():
            return {}
        payload = json.loads(path.read_text())
        return {name: {int(k): v for k, v in entries.items()} for name, entries in payload.items()}

    def check(self, annotator, episode_id, score) -> tuple[str, int, float | None]:
        """The validated entry, or a ``ValueError`` naming what is wrong (``KeyError`` for an unknown episode)."""
        if not isinstance(annotator, str) or not annotator.strip() or len(annotator) > 64:
            raise ValueError(f"the annotator must be a name of 1 to 64 characters, got {annotator!r}.")
        if isinstance(episode_id, bool) or not isinstance(episode_id, int):
            raise ValueError(f"the episode id must be an integer, got {episode_id!r}.")
        if episode_id not in self._known:
            raise KeyError(f"episode {episode_id} is not in the labelling queue.")
        if score is None:
            return annotator.strip(), episode_id, None
        if isinstance(score, bool) or not isinstance(score, (int, float)) or not math.isfinite(score):
            raise ValueError(f"the score must be a finite number, got {score!r}.")
        if self.binary and score not in (0, 1):
            raise ValueError(f"binary feedback takes 0 (bad) or 1 (good), got {score!r}.")
        if not self.low <= score <= self.high:
            raise ValueError(f"the score must lie in [{self.low}, {self.high}], got {score!r}.")
        return annotator.strip(), episode_id, float(score)

    def record(self, annotator, episode_id, score) -> None:
        """Stores ``annotator``'s score of ``episode_id`` (``None``: skipped), after :meth:`check`."""
        annotator, episode_id, score = self.check(annotator, episode_id, score)
        with self._locked():
            labels = self.labels()
            labels.setdefault(annotator, {})[episode_id] = score
            atomic_write_json(
                self.directory / LABELS_FILE,
                {name: {str(k): v for k, v in entries.items()} for name, entries in labels.items()},
            )
            atomic_write_json(self.directory / SCORES_FILE, {str(k): v for k, v in self.mean_scores(labels).items()})

    def mean_scores(self, labels: dict | None = None) -> dict[int, float]:
        """The mean over annotators of every scored (not skipped) episode, by id."""
        labels = self.labels() if labels is None else labels
        given: dict[int, list[float]] = {}
        for entries in labels.values():
            for episode_id, score in entries.items():
                if score is not None:
                    given.setdefault(episode_id, []).append(score)
        return {episode_id: sum(scores) / len(scores) for episode_id, scores in sorted(given.items())}

    def next_episode(self, annotator: str) -> int | None:
        """The first queued episode ``annotator`` has neither scored nor skipped, or None when done."""
        done = self.labels().get(annotator.strip(), {})
        return next((episode_id for episode_id in self.queue if episode_id not in done), None)

    def progress(self, annotator: str) -> tuple[int, int]:
        done = self.labels().get(annotator.strip(), {})
        return sum(episode_id in done for episode_id in self.queue), len(self.queue)

    def agreement(self) -> dict:
        """Per pair of annotators, over the episodes both scored: how many, the mean absolute difference and, from
        three common episodes on, Pearson's correlation."""
        labels = self.labels()
        names = sorted(labels)
        pairs = []
        for i, a in enumerate(names):
            for b in names[i + 1 :]:
                common = [k for k, v in labels[a].items() if v is not None and labels[b].get(k) is not None]
                if not common:
                    continue
                x = torch.tensor([labels[a][k] for k in common], dtype=torch.float64)
                y = torch.tensor([labels[b][k] for k in common], dtype=torch.float64)
                pair = {
                    "annotators": [a, b],
                    "episodes": len(common),
                    "mean_abs_difference": float((x - y).abs().mean()),
                }
                if len(common) >= 3 and x.std() > 0 and y.std() > 0:
                    pair["pearson"] = float(torch.corrcoef(torch.stack([x, y]))[0, 1])
                pairs.append(pair)
        return {"annotators": names, "pairs": pairs}
