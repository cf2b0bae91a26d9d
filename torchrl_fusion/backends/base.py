"""Units of work and the backends that run them: in this process, or as Ray tasks on a cluster."""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Iterator, Sequence

from tqdm.auto import tqdm

__all__ = ["LocalBackend", "UnitFailed", "WorkUnit", "call_unit", "check_units"]


@dataclass
class WorkUnit:
    """One piece of work: ``function(*args)``, started once every unit named in ``after`` has finished.

    ``function`` must be importable by name (a module-level function) so that a Ray worker can run it; ``args``
    must pickle. ``key`` names the unit in progress bars and errors and must be unique in a batch.

    Args:
        key (str): e.g. ``"grid_table2/preference: evaluate dynamic seed 103"``.
        function (callable): what the unit runs.
        args (tuple): its arguments.
        after (sequence of str): keys of the units of the same batch that must finish first.
        num_cpus (float): CPUs the unit occupies (Ray schedules by it; e.g. a collector's worker processes).
    """

    key: str
    function: Callable
    args: tuple = ()
    after: Sequence[str] = field(default_factory=tuple)
    num_cpus: float = 1.0


class UnitFailed(RuntimeError):
    """A unit raised: the message names the unit; the original error is the cause."""


def check_units(units: Sequence[WorkUnit]) -> None:
    """Raises ``ValueError`` for duplicate keys or an ``after`` that names no earlier unit (the batch must be in
    dependency order, which also rules out cycles)."""
    seen = set()
    for unit in units:
        if unit.key in seen:
            raise ValueError(f"two units are named {unit.key!r}.")
        missing = [key for key in unit.after if key not in seen]
        if missing:
            raise ValueError(f"unit {unit.key!r} waits for {missing}, which are not earlier units of the batch.")
        seen.add(unit.key)


def call_unit(function: Callable, args: tuple, cwd: str | None = None, threads: int | None = None, *_after) -> Any:
    """Runs one unit where a backend placed it: in ``cwd`` (the driver's, so that relative paths in a config name the
    same files) with ``threads`` torch threads (the driver's, so that results match a local run's bit for bit).
    ``_after`` holds the results of the units it waited for (Ray resolves them before the call); they are unused."""
    import torch

    previous_cwd, previous_threads = os.getcwd(), torch.get_num_threads()
    try:
        if cwd is not None:
            os.chdir(cwd)
        if threads is not None:
            torch.set_num_threads(threads)
        return function(*args)
    finally:
        os.chdir(previous_cwd)
        torch.set_num_threads(previous_threads)


class LocalBackend:
    """Runs units one after another in this process, in the batch's order (which is a dependency order).

    Examples:
        >>> backend = LocalBackend()
        >>> [(unit.key, result) for unit, result in backend.run([WorkUnit("two", pow, (2, 1)), WorkUnit("four", pow, (2, 2))])]
        [('two', 2), ('four', 4)]
    """

    name = "local"

    def run(self, units: Sequence[WorkUnit], desc: str = "units") -> Iterator[tuple[WorkUnit, Any]]:
        """Yields ``(unit, result)`` as each unit finishes; a unit that raises stops the batch with
        :class:`UnitFailed` (the units yielded before it are finished)."""
        check_units(units)
        for unit in tqdm(units, desc=desc, mininterval=2.0, disable=not units):
            try:
                result = unit.function(*unit.args)
            except Exception as err:
                raise UnitFailed(f"{unit.key} failed: {type(err).__name__}: {err}") from err
            yield unit, result

    def describe(self) -> str:
        return "local (this process)"


def eta_line(done: int, total: int, started: float) -> str:
    """``12/50 units, 40 s elapsed, ETA 127 s``: progress for logs that are not a terminal."""
    elapsed = time.perf_counter() - started
    eta = elapsed / done * (total - done) if done else float("nan")
    return f"{done}/{total} units, {elapsed:.0f} s elapsed, ETA {eta:.0f} s"
