"""Scores beside a trajectory storage, and a user's score or comparison file (CSV or JSON), every entry checked."""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path

import torch

from torchrl_fusion._checks import check_finite_float

__all__ = ["ScoreFileError", "read_pair_file", "read_score_file"]


class ScoreFileError(ValueError):
    """A score file (a user's, or the ``scores.json`` beside a storage) that cannot be read as scores of stored
    episodes; the message names the file, the row or key and what is wrong."""


def _parse_scores(payload, where: Path, stored_ids: torch.Tensor) -> dict[str, dict[int, float]]:
    if not isinstance(payload, dict) or not all(isinstance(v, dict) for v in payload.values()):
        raise ScoreFileError(f"{where}: expected {{name: {{episode id: score}}}}.")
    scores = {}
    for name, values in payload.items():
        table = {
            _episode_id(k, f"{name!r} key {k!r}", where): _score(v, f"{name!r} key {k!r}", where, from_text=False)
            for k, v in values.items()
        }
        unknown = sorted(set(table) - set(stored_ids.tolist()))
        if unknown:
            raise ScoreFileError(f"{where}: scores {name!r} of episodes {unknown[:5]} that the storage does not hold.")
        scores[name] = table
    return scores


def _episode_id(value, where: str, path: Path) -> int:
    text = str(value).strip() if value is not None else ""
    if isinstance(value, bool) or not text.lstrip("-").isdigit():
        raise ScoreFileError(f"{path}: {where}: the episode id must be an integer, got {value!r}.")
    return int(text)


def _score(value, where: str, path: Path, *, from_text: bool) -> float:
    # JSON scores must be numbers (not true/false, not "2.5"); CSV fields are text and must parse as one.
    if isinstance(value, bool) or value is None or (not from_text and not isinstance(value, (int, float))):
        raise ScoreFileError(f"{path}: {where}: the score must be a number, got {value!r}.")
    try:
        return check_finite_float(value, f"{path}: {where}: the score")
    except ValueError as err:
        raise ScoreFileError(str(err)) from None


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
            raise ScoreFileError(f"{path}: {where}: duplicate episode id {episode_id}.")
        scores[episode_id] = score

    if path.suffix.lower() == ".json":

        def pairs(items):
            mapping = dict(items)
            if len(mapping) != len(items):  # a set of seen keys finds the first repeat in one pass
                seen = set()
                duplicate = next(key for key, _ in items if key in seen or seen.add(key))
                raise ScoreFileError(f"{path}: duplicate key {duplicate!r}.")
            return mapping

        try:
            payload = json.loads(path.read_text(), object_pairs_hook=pairs, parse_constant=lambda name: name)
        except json.JSONDecodeError as err:
            raise ScoreFileError(f"{path}: not valid JSON ({err}).") from None
        if not isinstance(payload, dict):
            raise ScoreFileError(f"{path}: expected a JSON object mapping episode ids to scores.")
        for key, value in payload.items():
            where = f"key {key!r}"
            add(_episode_id(key, where, path), _score(value, where, path, from_text=False), where)
    else:
        with open(path, newline="") as f:
            reader = csv.DictReader(f)
            if reader.fieldnames is None or not {"episode_id", "score"} <= set(reader.fieldnames):
                raise ScoreFileError(
                    f"{path}: the CSV header must name the columns 'episode_id' and 'score', got {reader.fieldnames}."
                )
            for row_number, row in enumerate(reader, start=1):
                where = f"row {row_number}"
                if row.get(None) is not None or None in row.values():
                    raise ScoreFileError(
                        f"{path}: {where}: expected {len(reader.fieldnames)} fields "
                        f"({', '.join(reader.fieldnames)}), got {row.get(None) and 'more' or 'fewer'}."
                    )
                add(
                    _episode_id(row["episode_id"], where, path),
                    _score(row["score"], where, path, from_text=True),
                    where,
                )
    return scores


PAIR_FIELDS = ("first", "second", "preference")
"""The fields of a comparison (:func:`read_pair_file`)."""


def read_pair_file(path: str | os.PathLike) -> list[tuple[int, int, float]]:
    """Reads a user's comparisons of stored episodes: a CSV with columns ``first,second,preference`` or a JSON list of
    ``{"first": id, "second": id, "preference": y}`` — what the labelling app writes in pairwise mode.

    ``preference`` is how much the first episode is the closer one to the wish: 1 the first, 0 the second, 0.5 equal
    (a mean over annotators lies between). Every entry is checked: integer episode ids, two different episodes, a
    finite number in [0, 1] (JSON: a number, not a string or a boolean), no missing or unnamed field (other named
    fields, an annotator's name say, are ignored). A bad entry is a
    ``ValueError`` naming the row (CSV, 1-based after the header) or the entry (JSON, 0-based). A pair may appear more
    than once (two annotators' answers).

    Returns:
        list of ``(first, second, preference)``, in the file's order.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"comparison file {path} does not exist.")
    if path.suffix.lower() == ".json":
        try:
            payload = json.loads(path.read_text(), parse_constant=lambda name: name)
        except json.JSONDecodeError as err:
            raise ScoreFileError(f"{path}: not valid JSON ({err}).") from None
        if not isinstance(payload, list) or not all(isinstance(entry, dict) for entry in payload):
            raise ScoreFileError(f"{path}: expected a JSON list of {{first, second, preference}} objects.")
        rows, from_text = [(f"entry {i}", entry) for i, entry in enumerate(payload)], False
    else:
        with open(path, newline="") as f:
            reader = csv.DictReader(f)
            if reader.fieldnames is None or not set(PAIR_FIELDS) <= set(reader.fieldnames):
                raise ScoreFileError(
                    f"{path}: the CSV header must name the columns {', '.join(PAIR_FIELDS)}, got {reader.fieldnames}."
                )
            rows, from_text = [(f"row {n}", row) for n, row in enumerate(reader, start=1)], True
    comparisons = []
    for where, row in rows:
        if None in row or any(row.get(key) is None for key in PAIR_FIELDS):  # a CSV row's unnamed or missing field
            raise ScoreFileError(f"{path}: {where}: expected the fields {', '.join(PAIR_FIELDS)}, got {row}.")
        first, second = (_episode_id(row[key], f"{where} {key!r}", path) for key in PAIR_FIELDS[:2])
        if first == second:
            raise ScoreFileError(f"{path}: {where}: compares episode {first} with itself.")
        preference = _score(row["preference"], f"{where} 'preference'", path, from_text=from_text)
        if not 0.0 <= preference <= 1.0:
            raise ScoreFileError(
                f"{path}: {where}: the preference must lie in [0, 1] (1: the first is closer, 0: the second, "
                f"0.5: equal), got {preference}."
            )
        comparisons.append((first, second, preference))
    return comparisons
