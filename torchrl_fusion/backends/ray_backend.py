"""The Ray backend: each unit of work is a Ray task, on a local Ray instance or on a cluster."""

from __future__ import annotations

import os
import time
from typing import Any, Iterator, Sequence

from tqdm.auto import tqdm

from torchrl_fusion.backends.base import UnitFailed, WorkUnit, call_unit, check_units, eta_line

__all__ = ["RayBackend"]


class RayBackend:
    """Runs units as Ray tasks: all are submitted at once, each waits for the units in its ``after``, and Ray places
    them on the CPUs it has (``num_cpus`` per unit).

    A unit whose worker process or node dies is run again, up to ``max_retries`` times (Ray's task retries); a unit
    that raises is not retried, and the batch stops with :class:`~torchrl_fusion.backends.UnitFailed` after
    cancelling the units not finished yet. Results come back to the driver, which alone writes them, so a retried
    unit's result is written once.

    Every worker must see the driver's working directory at the same path (one machine, or a shared file system
    on a cluster): units run there, so the run directories a config names are the driver's.

    Args:
        address (str, optional): a running cluster's address (``"auto"``, ``"10.0.0.1:6379"``,
            ``"ray://host:10001"``); ``None`` starts a local Ray instance (or reuses the one this process started).
        num_cpus (int, optional): CPUs of the local instance (``None``: all of the machine's); ignored with ``address``.
        max_retries (int): how many times a unit whose worker died is run again.
        threads (int, optional): torch threads per unit; ``None``: the driver's count, which makes a unit's floats
            those of the same unit run locally (Ray would otherwise give each worker ``num_cpus`` threads).
        log (callable): where the progress line (units done / total, ETA) goes every ``log_every`` seconds.
        log_every (float): seconds between progress lines.

    Examples:
        >>> from torchrl_fusion.backends import WorkUnit
        >>> backend = RayBackend(num_cpus=2)  # doctest: +SKIP
        >>> [result for _, result in backend.run([WorkUnit("four", pow, (2, 2))])]  # doctest: +SKIP
        [4]
    """

    name = "ray"

    def __init__(
        self,
        address: str | None = None,
        num_cpus: int | None = None,
        max_retries: int = 3,
        threads: int | None = None,
        log=print,
        log_every: float = 60.0,
    ) -> None:
        try:
            import ray  # noqa: F401
        except ImportError as err:
            raise ImportError(
                "backend.name=ray needs Ray: pip install 'torchrl_fusion[ray]' (or pip install ray)."
            ) from err
        if max_retries < 0:
            raise ValueError(f"max_retries must be >= 0, got {max_retries}.")
        if num_cpus is not None and num_cpus < 1:
            raise ValueError(f"num_cpus must be >= 1, got {num_cpus}.")
        self.address, self.num_cpus, self.max_retries = address, num_cpus, max_retries
        self.threads, self.log, self.log_every = threads, log, log_every

    def _init(self):
        import ray

        if not ray.is_initialized():
            os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")  # no telemetry: the machines may have no internet
            options = dict(include_dashboard=False, log_to_driver=True)
            if self.address is None:
                options["num_cpus"] = self.num_cpus
            ray.init(address=self.address, **options)
        return ray

    def describe(self) -> str:
        ray = self._init()
        where = self.address or "local instance"
        return f"ray ({where}, {int(ray.cluster_resources().get('CPU', 0))} CPUs)"

    def run(self, units: Sequence[WorkUnit], desc: str = "units") -> Iterator[tuple[WorkUnit, Any]]:
        """Yields ``(unit, result)`` in the order the units finish."""
        import torch

        check_units(units)
        if not units:
            return
        ray = self._init()
        cpus = ray.cluster_resources().get("CPU", 0)
        too_big = [unit for unit in units if unit.num_cpus > cpus]
        if too_big:  # Ray would wait for such a CPU count forever
            raise ValueError(
                f"unit {too_big[0].key!r} needs {too_big[0].num_cpus:g} CPUs but the Ray cluster has {cpus:g}: "
                f"give it more CPUs, or fewer per unit (an evaluation unit takes env.num_workers CPUs)."
            )
        task = ray.remote(call_unit)
        threads = self.threads if self.threads is not None else torch.get_num_threads()
        cwd = os.getcwd()
        refs, by_ref = {}, {}
        for unit in units:
            ref = task.options(
                num_cpus=unit.num_cpus, max_retries=self.max_retries, retry_exceptions=False, name=unit.key[:120]
            ).remote(unit.function, unit.args, cwd, threads, *[refs[key] for key in unit.after])
            refs[unit.key], by_ref[ref] = ref, unit
        pending, started, last_log = list(by_ref), time.perf_counter(), time.perf_counter()
        try:
            with tqdm(total=len(units), desc=desc, mininterval=2.0) as bar:
                while pending:
                    done, pending = ray.wait(pending, num_returns=1, timeout=self.log_every)
                    for ref in done:
                        unit = by_ref[ref]
                        try:
                            result = ray.get(ref)
                        except Exception as err:
                            cause = getattr(err, "cause", None) or err
                            raise UnitFailed(f"{unit.key} failed on Ray: {type(cause).__name__}: {cause}") from err
                        bar.update(1)
                        yield unit, result
                    if time.perf_counter() - last_log >= self.log_every:
                        self.log(f"[ray] {desc}: {eta_line(len(units) - len(pending), len(units), started)}")
                        last_log = time.perf_counter()
        finally:
            for ref in pending:  # stopped early (a failure, an interrupt): do not leave work running on the cluster
                ray.cancel(ref, force=True)
