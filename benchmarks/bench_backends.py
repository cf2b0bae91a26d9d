"""Scaling of a Highway evaluation: one process, a 2-worker ``MultiSyncCollector``, and the Ray backend on 1 and 2 CPUs.

Usage: python -m benchmarks.bench_backends [--seeds 8] [--episodes 8] [--out benchmarks/backends.json]

Evaluates the committed Highway Table 4 preference checkpoints (``results/highway_table4/preference``, DQN and dynamic
fusion) in scratch run directories under ``runs/bench_backends/``, once per setting, and prints each setting's wall
time (Ray's worker start-up included: each Ray setting starts a fresh local instance), its speed-up over one process,
and whether its results equal the one-process run's. A measurement, not a test.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import time
from pathlib import Path

import torch

REPO = Path(__file__).resolve().parents[1]
RUN = "results/highway_table4/preference"


def _evaluate(name: str, seeds: int, episodes: int, backend: dict, overrides=()) -> tuple[float, dict]:
    from torchrl_fusion.backends import make_backend
    from torchrl_fusion.pipeline import evaluate, load_config

    run_dir = REPO / "runs" / "bench_backends" / name
    shutil.rmtree(run_dir, ignore_errors=True)
    config = load_config(
        REPO / "results" / "highway_table4" / "preference.yaml",
        [
            f"run.dir={run_dir}",
            f"run.inherit=[{REPO / RUN},{REPO / 'results/highway/task'}]",
            "evaluate.methods=[dqn,dynamic]",
            f"evaluate.seeds={seeds}",
            f"evaluate.episodes={episodes}",
            *overrides,
        ],
    )
    backend = make_backend(backend, log=lambda *_: None)
    started = time.perf_counter()
    out = evaluate(config, backend)
    seconds = time.perf_counter() - started
    if backend.name == "ray":
        import ray

        ray.shutdown()
    return seconds, {"results": out["results"], "per_seed": out["per_seed"]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=8)
    parser.add_argument("--episodes", type=int, default=8)
    parser.add_argument("--out", default=str(Path(__file__).with_name("backends.json")))
    args = parser.parse_args()
    os.chdir(REPO)
    cases = [
        # Highway's default is a 2-worker MultiSyncCollector; a unit on Ray takes env.num_workers CPUs, so 1 here.
        ("one process", {"name": "local"}, ["env.num_workers=1"]),
        ("MultiSyncCollector, 2 workers", {"name": "local"}, ["env.num_workers=2"]),
        ("ray, 1 CPU", {"name": "ray", "num_cpus": 1}, ["env.num_workers=1"]),
        ("ray, 2 CPUs", {"name": "ray", "num_cpus": 2}, ["env.num_workers=1"]),
        ("ray, 2 CPUs, 1 thread per unit", {"name": "ray", "num_cpus": 2, "threads": 1}, ["env.num_workers=1"]),
    ]
    rows, reference = [], None
    for label, backend, overrides in cases:
        name = label.replace(",", "").replace(" ", "_")
        seconds, results = _evaluate(name, args.seeds, args.episodes, backend, overrides)
        reference = reference or (seconds, results)
        rows.append(
            {
                "setting": label,
                "seconds": round(seconds, 1),
                "speedup": round(reference[0] / seconds, 2),
                "same_results_as_one_process": results == reference[1],
            }
        )
        print(
            f"{label:<32} {seconds:7.1f} s   ×{reference[0] / seconds:4.2f}   "
            f"same results as one process: {results == reference[1]}",
            flush=True,
        )
    units = 2 * args.seeds
    summary = {
        "machine": {"platform": platform.platform(), "cpus": os.cpu_count(), "torch": torch.__version__},
        "workload": f"{RUN}: dqn and dynamic × {args.seeds} seeds × {args.episodes} episodes ({units} units)",
        "rows": rows,
        "seconds_per_episode_one_process": round(rows[0]["seconds"] / (units * args.episodes), 3),
    }
    Path(args.out).write_text(json.dumps(summary, indent=2) + "\n")
    print(f"one process: {summary['seconds_per_episode_one_process']} s per episode; wrote {args.out}")


if __name__ == "__main__":
    main()
