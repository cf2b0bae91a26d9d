"""Timing helpers for the benchmarks: medians over repeats, after a warm-up."""

from __future__ import annotations

import platform
import statistics
import time
from pathlib import Path
from typing import Callable

import torch


def median_seconds(function: Callable[[], object], *, repeats: int = 7, warmup: int = 2, inner: int = 1) -> float:
    """Median wall time of ``inner`` calls of ``function`` (per call), over ``repeats`` repeats."""
    for _ in range(warmup):
        function()
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(inner):
            function()
        samples.append((time.perf_counter() - start) / inner)
    return statistics.median(samples)


def machine_description() -> dict:
    """The processor, its model name (from ``/proc/cpuinfo`` where there is one) and torch's thread count."""
    machine = {"processor": platform.processor() or platform.machine(), "threads": torch.get_num_threads()}
    try:
        machine["cpu"] = next(
            line.split(":", 1)[1].strip()
            for line in Path("/proc/cpuinfo").read_text().splitlines()
            if line.startswith("model name")
        )
    except (OSError, StopIteration):
        pass
    return machine
