"""What a trajectory storage on disk must satisfy to be read: whole committed episodes, content matching its recorded
checksums; every violation raised as :class:`StorageDamaged`, naming the file."""

from __future__ import annotations

import functools
from pathlib import Path

import torch
from tensordict import TensorDictBase

from torchrl_fusion.data.score_files import ScoreFileError
from torchrl_fusion.data.storage_files import EPISODE_KEY, STEP_KEY, _checksum

__all__ = ["StorageDamaged", "check_committed", "verify_checksums"]


class StorageDamaged(ValueError):
    """A trajectory storage on disk that cannot be read as it was written: a damaged or hand-edited index, a missing
    or truncated memmap, committed content whose checksum differs, scores of episodes it does not hold. The message
    names the file (and, for a checksum, the field and the episodes)."""


def _named_damage(load):
    """Every ``ValueError`` met while opening a storage is about its files: raise it as :class:`StorageDamaged`."""

    @functools.wraps(load)
    def opened(*args, **kwargs):
        try:
            return load(*args, **kwargs)
        except (StorageDamaged, ScoreFileError):
            raise
        except ValueError as err:
            raise StorageDamaged(str(err)) from err

    return opened


def check_committed(
    steps: TensorDictBase,
    starts: torch.Tensor,
    lengths: torch.Tensor,
    ids: torch.Tensor,
    num_episodes: int,
    where: Path,
) -> None:
    """The committed steps are whole episodes with ids 0..K-1, as the index says (else a damaged memmap)."""
    num_steps = int(lengths.sum())
    step = steps.get(STEP_KEY)[:num_steps]
    done = steps.get(("next", "done"))[:num_steps].reshape(-1)
    ends = starts + lengths - 1
    expected_step = torch.arange(num_steps) - starts.repeat_interleave(lengths)
    problem = None
    if len(ids) != num_episodes or not torch.equal(ids, torch.arange(num_episodes)):
        problem = (
            f"{where / (EPISODE_KEY + '.memmap')} holds episode ids {ids[:5].tolist()}... "
            f"({len(ids)} episodes) but the index commits {num_episodes} episodes 0..{num_episodes - 1}"
        )
    elif not torch.equal(step, expected_step):
        problem = f"{where / (STEP_KEY + '.memmap')} does not count 0, 1, ... within each stored episode"
    elif not done[ends].all() or int(done.sum()) != num_episodes:
        problem = f"{where / 'next' / 'done.memmap'} does not end every stored episode (and only there)"
    if problem is not None:
        raise ValueError(f"the trajectory storage is damaged: {problem}. Restore it from a copy or recollect it.")


def verify_checksums(steps: TensorDictBase, checksums, fields, num_steps: int, info: Path) -> None:
    """Each committed extend's content against the CRC-32s its commit recorded (a storage written before they
    were recorded has none, and is read unverified)."""
    if not isinstance(checksums, list):
        raise ValueError(f"{info}: 'checksums' must be a list, got {type(checksums).__name__}.")
    for segment in checksums:
        try:
            start, end = (int(v) for v in segment["steps"])
            first, last = (int(v) for v in segment["episodes"])
            recorded = dict(segment["fields"])
        except (KeyError, TypeError, ValueError):
            raise ValueError(f"{info}: a checksum entry is damaged: {str(segment)[:120]}.") from None
        if not 0 <= start < end <= num_steps:
            raise ValueError(f"{info}: a checksum covers steps {start}–{end}, beyond the {num_steps} committed.")
        for field, digest in recorded.items():
            if field not in fields:
                raise ValueError(f"{info}: a checksum names the field {field!r}, which the index does not list.")
            if _checksum(steps.get(tuple(field.split("/")))[start:end]) != digest:
                raise ValueError(
                    f"the trajectory storage is damaged: {info.parent / 'storage' / (field + '.memmap')} does not "
                    f"hold what was written for episodes {first}–{last} (steps {start}–{end - 1}): its CRC-32 "
                    f"differs from the one {info} recorded. Restore the file or regenerate the run's storage."
                )
