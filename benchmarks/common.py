"""Timing helpers for the benchmarks: medians over repeats, after a warm-up."""

from __future__ import annotations

import statistics
import time
from typing import Callable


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
