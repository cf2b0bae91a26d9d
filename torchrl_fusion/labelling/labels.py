"""Scores given by people, per annotator, written atomically as they are given."""

from __future__ import annotations

import contextlib
import fcntl
import json
import math
import os
import threading
from pathlib import Path

import torch

from torchrl_fusion._io import atomic_write_json

__all__ = ["LabelStore", "LabelsDamaged", "labelling_queue"]

LABELS_FILE, SCORES_FILE = "labels.json", "scores.json"


class LabelsDamaged(ValueError):
    """``labels.json`` cannot be read as the store writes it (the message names the file and what is wrong)."""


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
    annotators or a restart never lose a score. Reads are cached while the file is unchanged (its size, inode and
    modification time), and the agreement between annotators is kept per pair and updated by each score this store
    records — a request costs the same with 3 annotators or 300.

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
        self._cached: tuple[tuple, dict] | None = None  # (file signature, labels)
        self._pairs: dict[tuple[str, str], list[float]] = {}  # the agreement sums of the cached labels
        self._remove_stale_temporaries()

    def _remove_stale_temporaries(self) -> None:
        """Deletes the half-written temporaries (``.labels.json.<pid>.<thread>.tmp``) of writers that were killed."""
        for tmp in self.directory.glob(".*.json.*.tmp"):
            try:
                pid = int(tmp.name.split(".")[3])
                os.kill(pid, 0)  # still running: its write is in progress
            except ProcessLookupError:
                tmp.unlink(missing_ok=True)
            except (ValueError, IndexError, PermissionError):
                continue

    @contextlib.contextmanager
    def _locked(self):
        with self._thread_lock, open(self.directory / ".labels.lock", "a") as handle:
            fcntl.flock(handle, fcntl.LOCK_EX)
            try:
                yield
            finally:
                fcntl.flock(handle, fcntl.LOCK_UN)

    def _signature(self) -> tuple | None:
        try:
            stat = (self.directory / LABELS_FILE).stat()
        except FileNotFoundError:
            return None
        return stat.st_size, stat.st_ino, stat.st_mtime_ns

    def labels(self) -> dict[str, dict[int, float | None]]:
        """``{annotator: {episode id: score, or None for a skip}}`` (do not modify the returned dict).

        Raises:
            LabelsDamaged: the file is not what :meth:`record` writes (truncated, edited by hand, another program's).
        """
        signature = self._signature()
        if self._cached is not None and self._cached[0] == signature:
            return self._cached[1]
        labels = self._read() if signature is not None else {}
        self._cached = (signature, labels)
        self._pairs = _pair_sums(labels)
        return labels

    def _read(self) -> dict[str, dict[int, float | None]]:
        path = self.directory / LABELS_FILE
        try:
            payload = json.loads(path.read_text())
            if not isinstance(payload, dict):
                raise ValueError("not a JSON object of annotators")
            labels = {}
            for name, entries in payload.items():
                if not isinstance(entries, dict):
                    raise ValueError(f"annotator {name[:64]!r} holds {type(entries).__name__}, not scores by episode")
                scores = {}
                for key, value in entries.items():
                    if value is not None and (
                        isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value)
                    ):
                        raise ValueError(f"annotator {name[:64]!r}, episode {key[:20]!r}: {value!r} is not a score")
                    scores[int(key)] = value
                labels[name] = scores
        except (ValueError, RecursionError, UnicodeDecodeError) as err:
            raise LabelsDamaged(
                f"{path} is damaged ({str(err)[:160]}); move it away to start over, or restore it (scores.json beside "
                f"it holds the merged means of the last good write)."
            ) from None
        return labels

    def check(self, annotator, episode_id, score) -> tuple[str, int, float | None]:
        """The validated entry, or a ``ValueError`` naming what is wrong (``KeyError`` for an unknown episode)."""
        if not isinstance(annotator, str) or not annotator.strip() or len(annotator) > 64:
            raise ValueError(f"the annotator must be a name of 1 to 64 characters, got {str(annotator)[:80]!r}.")
        if isinstance(episode_id, bool) or not isinstance(episode_id, int):
            raise ValueError(f"the episode id must be an integer, got {str(episode_id)[:40]!r}.")
        if episode_id not in self._known:
            raise KeyError(f"episode {episode_id} is not in the labelling queue.")
        if score is None:
            return annotator.strip(), episode_id, None
        if isinstance(score, bool) or not isinstance(score, (int, float)) or not _finite(score):
            raise ValueError(f"the score must be a finite number, got {str(score)[:40]!r}.")
        if self.binary and score not in (0, 1):
            raise ValueError(f"binary feedback takes 0 (bad) or 1 (good), got {score!r}.")
        if not self.low <= score <= self.high:
            raise ValueError(f"the score must lie in [{self.low}, {self.high}], got {score!r}.")
        return annotator.strip(), episode_id, float(score)

    def record(self, annotator, episode_id, score) -> None:
        """Stores ``annotator``'s score of ``episode_id`` (``None``: skipped), after :meth:`check`; a second score of
        the same episode revises the first."""
        annotator, episode_id, score = self.check(annotator, episode_id, score)
        self._write(annotator, episode_id, score)

    def undo(self, annotator) -> int | None:
        """Withdraws ``annotator``'s most recent score or skip; returns its episode id (queued again), or None when
        there is nothing to undo."""
        if not isinstance(annotator, str) or not annotator.strip() or len(annotator) > 64:
            raise ValueError(f"the annotator must be a name of 1 to 64 characters, got {str(annotator)[:80]!r}.")
        entries = self.labels().get(annotator.strip(), {})
        if not entries:
            return None
        episode_id = next(reversed(entries))
        self._write(annotator.strip(), episode_id, None, withdraw=True)
        return episode_id

    def _write(self, annotator: str, episode_id: int, score, withdraw: bool = False) -> None:
        with self._locked():
            labels = {name: dict(entries) for name, entries in self.labels().items()}
            mine = labels.setdefault(annotator, {})
            previous = mine.pop(episode_id, None)  # a revision goes last: undo withdraws the latest answer
            if not withdraw:
                mine[episode_id] = score
            if not mine:
                del labels[annotator]
            atomic_write_json(
                self.directory / LABELS_FILE,
                {name: {str(k): v for k, v in entries.items()} for name, entries in labels.items()},
            )
            atomic_write_json(self.directory / SCORES_FILE, {str(k): v for k, v in self.mean_scores(labels).items()})
            # Only the pairs of this annotator and those who scored this episode change.
            for other, entries in labels.items():
                given = entries.get(episode_id)
                if other == annotator or given is None:
                    continue
                if previous is not None:
                    _add_pair(self._pairs, annotator, previous, other, given, sign=-1.0)
                if score is not None and not withdraw:
                    _add_pair(self._pairs, annotator, score, other, given, sign=1.0)
            self._cached = (self._signature(), labels)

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
        """``(answered, queued)``: the queued episodes ``annotator`` has scored or skipped, and the queue's length."""
        done = self.labels().get(annotator.strip(), {})
        return sum(episode_id in done for episode_id in self.queue), len(self.queue)

    def skipped(self, annotator: str) -> int:
        """How many of its answers ``annotator`` skipped (counted in :meth:`progress`, never a score)."""
        return sum(score is None for score in self.labels().get(annotator.strip(), {}).values())

    def agreement(self) -> dict:
        """Per pair of annotators, over the episodes both scored: how many, the mean absolute difference and, from
        three common episodes on, Pearson's correlation."""
        names = sorted(self.labels())
        pairs = []
        for (a, b), (n, sx, sy, sxx, syy, sxy, sabs) in sorted(self._pairs.items()):
            if n < 0.5:
                continue
            count = int(round(n))
            pair = {"annotators": [a, b], "episodes": count, "mean_abs_difference": sabs / n}
            var_x, var_y = sxx - sx * sx / n, syy - sy * sy / n
            if count >= 3 and var_x > 1e-12 * max(sxx, 1.0) and var_y > 1e-12 * max(syy, 1.0):
                pair["pearson"] = max(-1.0, min(1.0, (sxy - sx * sy / n) / math.sqrt(var_x * var_y)))
            pairs.append(pair)
        return {"annotators": names, "pairs": pairs}


def _finite(number) -> bool:
    try:
        return math.isfinite(number)
    except OverflowError:  # an integer too large for a float
        return False


def _add_pair(pairs: dict, a: str, x: float, b: str, y: float, sign: float) -> None:
    """Adds (``sign=1``) or removes (``-1``) one common episode, ``a`` scoring ``x`` and ``b`` ``y``, from their pair's
    sums ``[n, Σx, Σy, Σx², Σy², Σxy, Σ|x−y|]`` (kept with ``a < b``)."""
    if b < a:
        a, b, x, y = b, a, y, x
    sums = pairs.setdefault((a, b), [0.0] * 7)
    for i, value in enumerate((1.0, x, y, x * x, y * y, x * y, abs(x - y))):
        sums[i] += sign * value


def _pair_sums(labels: dict) -> dict:
    """The agreement sums of every pair of annotators, from all their scores."""
    by_episode: dict[int, list[tuple[str, float]]] = {}
    for name, entries in labels.items():
        for episode_id, score in entries.items():
            if score is not None:
                by_episode.setdefault(episode_id, []).append((name, score))
    pairs: dict = {}
    for scorers in by_episode.values():
        for i, (a, x) in enumerate(scorers):
            for b, y in scorers[i + 1 :]:
                _add_pair(pairs, a, x, b, y, sign=1.0)
    return pairs
