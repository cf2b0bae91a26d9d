"""Scores (or comparisons) given by people, per annotator, written atomically as they are given."""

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
from torchrl_fusion.feedback import draw_pairs

__all__ = ["LabelStore", "LabelsDamaged", "labelling_queue", "pair_queue"]

LABELS_FILE, SCORES_FILE, COMPARISONS_FILE, QUEUE_FILE = "labels.json", "scores.json", "comparisons.json", "queue.json"

PREFERENCES = (1.0, 0.5, 0.0)
"""A person's answers to "which of the two is closer to the wish": the first, equal, the second."""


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


def pair_queue(episode_ids: torch.Tensor, count: int, pairs: int, seed: int) -> list[tuple[int, int]]:
    """``pairs`` comparisons among the first ``count`` episodes of :func:`labelling_queue`, drawn as the simulated
    user's are (:func:`~torchrl_fusion.feedback.draw_pairs`, seeded by ``seed``), each unordered pair once.

    Examples:
        >>> queue = pair_queue(torch.arange(10), 6, 8, seed=0)
        >>> len(queue) <= 8 and all(a != b for a, b in queue)
        True
    """
    episodes = labelling_queue(episode_ids, count, seed)
    first, second = draw_pairs(len(episodes), pairs, torch.Generator().manual_seed(seed))
    queue, seen = [], set()
    for a, b in zip(first.tolist(), second.tolist()):
        if frozenset((a, b)) not in seen:  # a person is not asked the same question twice
            seen.add(frozenset((a, b)))
            queue.append((episodes[a], episodes[b]))
    return queue


class LabelStore:
    """Every annotator's scores (or skips) by episode id, in ``<directory>/labels.json``, and their mean per episode
    in ``<directory>/scores.json`` — the file ``intent.score_file`` reads. In pairwise mode the queue holds pairs of
    episodes, an answer says which of the two is closer to the wish (:data:`PREFERENCES`: 1 the first, 0.5 equal, 0
    the second), and the mean per pair goes to ``<directory>/comparisons.json`` — the file ``intent.pair_file`` reads.

    Each :meth:`record` reads the files, changes one entry and replaces both atomically while holding a lock on the
    directory (``fcntl.flock``, and a thread lock for one server's concurrent requests), so that two browser tabs, two
    annotators or a restart never lose a score. Reads are cached while the file is unchanged (its size, inode and
    modification time), and the agreement between annotators is kept per pair and updated by each score this store
    records — a request costs the same with 3 annotators or 300.

    Args:
        directory (path): where the two files live (created if missing).
        queue (list of int, or of (int, int) pairs): the episode ids that may be scored, or the pairs compared.
        score_range (tuple of float): the allowed scores, inclusive.
        binary (bool): scores are 0 (bad) or 1 (good) only.
        pairwise (bool): the queue holds pairs and the answers are :data:`PREFERENCES`.
    """

    def __init__(
        self, directory, queue: list, score_range: tuple[float, float], binary: bool = False, pairwise: bool = False
    ) -> None:
        if binary and pairwise:
            raise ValueError("feedback is binary or pairwise, not both.")
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)
        self.binary, self.pairwise = bool(binary), bool(pairwise)
        self.queue = [tuple(int(e) for e in item) for item in queue] if pairwise else list(queue)
        self.low, self.high = (0.0, 1.0) if binary or pairwise else (float(score_range[0]), float(score_range[1]))
        self._known = set(self.queue)
        self.queue = self._saved_order() or self.queue
        #: the episodes the queue shows (each pair's two, when pairwise)
        self.episode_ids = {e for item in self.queue for e in item} if pairwise else set(self.queue)
        self._thread_lock = threading.Lock()
        self._cached: tuple[tuple, dict] | None = None  # (file signature, labels)
        self._pairs: dict[tuple[str, str], list[float]] = {}  # the agreement sums of the cached labels
        self._remove_stale_temporaries()

    def _saved_order(self) -> list | None:
        """The order :meth:`reorder` saved, when it holds exactly this queue's items (else it is ignored: the queue
        was drawn again with other settings)."""
        try:
            order = [self._item(key) for key in json.loads((self.directory / QUEUE_FILE).read_text())]
        except (FileNotFoundError, ValueError, TypeError, AttributeError):
            return None
        return order if len(order) == len(self._known) and set(order) == self._known else None

    def reorder(self, order: list) -> None:
        """Puts the queue in ``order`` (the same items, each once), saved to ``queue.json`` so that a restart keeps
        it: an active ordering moves the episodes it wants scored next to the front."""
        order = [tuple(item) for item in order] if self.pairwise else list(order)
        if len(order) != len(self._known) or set(order) != self._known:
            raise ValueError("a new order of the labelling queue must hold each of its items once.")
        with self._locked():
            atomic_write_json(self.directory / QUEUE_FILE, [self._key(item) for item in order])
            self.queue = order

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

    def labels(self) -> dict[str, dict]:
        """``{annotator: {item: score, or None for a skip}}`` — an item is an episode id, or a pair ``(first, second)``
        in pairwise mode (do not modify the returned dict).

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

    def _item(self, key: str):
        """The queue item a ``labels.json`` key names (``"12"``, or ``"12,40"`` for a pair)."""
        if self.pairwise:
            if "," not in key:
                raise ValueError(f"key {key[:20]!r} names one episode: these are scores, not comparisons")
            first, second = key.split(",")
            return int(first), int(second)
        if "," in key:
            raise ValueError(f"key {key[:20]!r} names a pair: these are comparisons (intent.feedback=pairwise)")
        return int(key)

    def _key(self, item) -> str:
        return f"{item[0]},{item[1]}" if self.pairwise else str(item)

    def _read(self) -> dict[str, dict]:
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
                    scores[self._item(key)] = value
                labels[name] = scores
        except (ValueError, RecursionError, UnicodeDecodeError) as err:
            raise LabelsDamaged(
                f"{path} is damaged ({str(err)[:160]}); move it away to start over, or restore it (scores.json beside "
                f"it holds the merged means of the last good write)."
            ) from None
        return labels

    def check(self, annotator, item, score) -> tuple[str, int | tuple[int, int], float | None]:
        """The validated entry, or a ``ValueError`` naming what is wrong (``KeyError`` for an item not queued).

        ``item`` is an episode id, or in pairwise mode the pair ``[first, second]`` as queued."""
        if not isinstance(annotator, str) or not annotator.strip() or len(annotator) > 64:
            raise ValueError(f"the annotator must be a name of 1 to 64 characters, got {str(annotator)[:80]!r}.")
        if self.pairwise:
            if not isinstance(item, (list, tuple)) or len(item) != 2 or not all(_integer(e) for e in item):
                raise ValueError(f"a pair is two episode ids [first, second], got {str(item)[:60]!r}.")
            item = (item[0], item[1])
            if item not in self._known:
                raise KeyError(f"the pair {list(item)} is not in the labelling queue.")
        else:
            if not _integer(item):
                raise ValueError(f"the episode id must be an integer, got {str(item)[:40]!r}.")
            if item not in self._known:
                raise KeyError(f"episode {item} is not in the labelling queue.")
        if score is None:
            return annotator.strip(), item, None
        what = "preference" if self.pairwise else "score"
        if isinstance(score, bool) or not isinstance(score, (int, float)) or not _finite(score):
            raise ValueError(f"the {what} must be a finite number, got {str(score)[:40]!r}.")
        if self.binary and score not in (0, 1):
            raise ValueError(f"binary feedback takes 0 (bad) or 1 (good), got {score!r}.")
        if self.pairwise and score not in PREFERENCES:
            raise ValueError(
                f"a comparison takes 1 (the first is closer), 0.5 (equal) or 0 (the second), got {score!r}."
            )
        if not self.low <= score <= self.high:
            raise ValueError(f"the score must lie in [{self.low}, {self.high}], got {score!r}.")
        return annotator.strip(), item, float(score)

    def record(self, annotator, item, score) -> None:
        """Stores ``annotator``'s score of ``item`` (an episode id, or a pair; ``None``: skipped), after
        :meth:`check`; a second answer for the same item revises the first."""
        annotator, item, score = self.check(annotator, item, score)
        self._write(annotator, item, score)

    def undo(self, annotator) -> int | None:
        """Withdraws ``annotator``'s most recent score or skip; returns its item (queued again), or None when there is
        nothing to undo."""
        if not isinstance(annotator, str) or not annotator.strip() or len(annotator) > 64:
            raise ValueError(f"the annotator must be a name of 1 to 64 characters, got {str(annotator)[:80]!r}.")
        entries = self.labels().get(annotator.strip(), {})
        if not entries:
            return None
        episode_id = next(reversed(entries))
        self._write(annotator.strip(), episode_id, None, withdraw=True)
        return episode_id

    def _write(self, annotator: str, episode_id, score, withdraw: bool = False) -> None:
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
                {name: {self._key(k): v for k, v in entries.items()} for name, entries in labels.items()},
            )
            means = self.mean_scores(labels)
            if self.pairwise:  # what read_pair_file reads
                merged = [{"first": a, "second": b, "preference": y} for (a, b), y in means.items()]
                atomic_write_json(self.directory / COMPARISONS_FILE, merged)
            else:
                atomic_write_json(self.directory / SCORES_FILE, {str(k): v for k, v in means.items()})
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

    def mean_scores(self, labels: dict | None = None) -> dict:
        """The mean over annotators of every scored (not skipped) item, by item."""
        labels = self.labels() if labels is None else labels
        given: dict[int, list[float]] = {}
        for entries in labels.values():
            for episode_id, score in entries.items():
                if score is not None:
                    given.setdefault(episode_id, []).append(score)
        return {episode_id: sum(scores) / len(scores) for episode_id, scores in sorted(given.items())}

    def next_item(self, annotator: str):
        """The first queued item (episode id, or pair) ``annotator`` has neither answered nor skipped, or None when
        done."""
        done = self.labels().get(annotator.strip(), {})
        return next((item for item in self.queue if item not in done), None)

    def progress(self, annotator: str) -> tuple[int, int]:
        """``(answered, queued)``: the queued items ``annotator`` has answered or skipped, and the queue's length."""
        done = self.labels().get(annotator.strip(), {})
        return sum(item in done for item in self.queue), len(self.queue)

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


def _integer(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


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
