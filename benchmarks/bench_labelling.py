"""The labelling app's store with many annotators: a page refresh (agreement, progress, next episode) and a score.

Usage: python -m benchmarks.bench_labelling

150 annotators score the same 10 episodes (11,175 pairs in the agreement table); then the median over 20 refreshes
and the time of one more score (two files written and synced). A measurement, not a test.
"""

from __future__ import annotations

import random
import statistics
import tempfile
import time

from torchrl_fusion.labelling import LabelStore


def refresh_and_score(annotators: int = 150, episodes: int = 10) -> dict:
    with tempfile.TemporaryDirectory() as directory:
        store = LabelStore(directory, list(range(2 * episodes)), (0.0, 1.0))
        generator = random.Random(0)
        for a in range(annotators):
            for e in range(episodes):
                store.record(f"annotator{a}", e, generator.random())
        refreshes = []
        for _ in range(20):
            started = time.perf_counter()
            store.agreement(), store.next_item("annotator3"), store.progress("annotator3")
            refreshes.append(time.perf_counter() - started)
        started = time.perf_counter()
        store.record("annotator5", episodes, 0.5)
        score = time.perf_counter() - started
        pairs = len(store.agreement()["pairs"])
    return {"refresh_ms": 1e3 * statistics.median(refreshes), "score_ms": 1e3 * score, "pairs": pairs}


def main() -> None:
    row = refresh_and_score()
    print(
        f"150 annotators × 10 episodes ({row['pairs']} pairs): refresh {row['refresh_ms']:.0f} ms, one score "
        f"{row['score_ms']:.1f} ms"
    )


if __name__ == "__main__":
    main()
