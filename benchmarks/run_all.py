"""Runs every benchmark, prints the figures against their targets and writes benchmarks/results.json.

Usage: python -m benchmarks.run_all [--quick] [--out benchmarks/results.json]
Medians over repeats; measurements, not tests (nothing here asserts a time).
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import torch

from benchmarks import bench_envs, bench_fusion, bench_intent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--quick", action="store_true", help="fewer repeats and steps (a smoke run, figures are noisier)"
    )
    parser.add_argument("--out", default=str(Path(__file__).with_name("results.json")))
    args = parser.parse_args()
    torch.set_num_threads(torch.get_num_threads())
    started = time.perf_counter()
    repeats = 3 if args.quick else 7
    results = {
        "machine": {
            "platform": platform.platform(),
            "processor": platform.processor(),
            "cpus": torch.get_num_threads(),
            "torch": torch.__version__,
        }
    }

    print("1. fusion overhead per step (fused dynamic actor + DynamicTemperature vs greedy QValueActor, same Q-net)")
    results["fusion_overhead"] = bench_fusion.per_step_overhead(repeats=repeats)
    for row in results["fusion_overhead"]:
        print(
            f"   {row['setting']:<12} batch {row['batch']:>5}: greedy {row['greedy_ms']:8.3f} ms, fused {row['fused_ms']:8.3f} ms, "
            f"ratio {row['ratio']:.2f}; with a task-advantage budget {row['fused_with_budget_ms']:8.3f} ms"
            + ("   (target <= 2.0)" if row["setting"] == "grid pixels" and row["batch"] == 1024 else "")
        )
    beyond = results["fusion_overhead_beyond_networks"] = bench_fusion.overhead_beyond_networks(
        repeats=5 if args.quick else 15
    )
    for row in beyond:
        print(
            f"   highway, batch {row['batch']:>5}: the fused actor {row['full_us']:.0f} us, its two networks "
            f"{row['networks_us']:.0f} us, beyond them {row['overhead_us']:.0f} us ({100 * row['overhead_share']:.0f} %)"
            + ("   (target <= 20 %)" if row["batch"] == 1024 else "")
        )
    loop = results["highway_loop"] = bench_fusion.highway_loop(steps=60 if args.quick else 150)
    print(
        f"   highway evaluation loop: random {loop['random_steps_per_s']:.1f} steps/s, fused {loop['fused_steps_per_s']:.1f} "
        f"steps/s, ratio {loop['ratio']:.2f} (target >= 0.95)"
    )

    print("2. intent model step cost against time")
    cost = results["intent_step_cost"] = bench_intent.step_cost()
    print(
        f"   ours: t=10 {cost['ours_us'][10]:.0f} us, t=1000 {cost['ours_us'][1000]:.0f} us, ratio {cost['ours_ratio']:.2f} (target <= 1.10)"
    )
    print(
        f"   naive prefix re-run: t=10 {cost['naive_us'][10]:.0f} us, t=1000 {cost['naive_us'][1000]:.0f} us, ratio {cost['naive_ratio']:.1f}"
    )

    print("3. intent training throughput (RUDDERLoss update, 256 episodes x 50 steps)")
    train = results["intent_training"] = bench_intent.training_throughput(repeats=repeats)
    for name in ("ours", "per_step_loop"):
        print(
            f"   {name:<14}: {train[name]['ms_per_update']:.1f} ms/update, {train[name]['trajectory_steps_per_s']:.0f} trajectory-steps/s"
        )
    print(f"   speedup {train['speedup']:.2f} (target >= 2)")

    print("3b. intent update against episode length (batch 64; padding cut vs run, see bench_intent)")
    by_length = results["intent_update_by_length"] = bench_intent.update_cost_by_length(
        lengths=(50, 500) if args.quick else (50, 100, 200, 500, 1000), repeats=repeats
    )
    for steps, row in by_length.items():
        print(
            f"   T={steps:<5} full {row['full_cut_ms']:7.1f} ms   varied {row['varied_cut_ms']:7.1f} ms   "
            f"short {row['short_cut_ms']:7.1f} ms (uncut {row['short_uncut_ms']:.1f}: x{row['short_speedup']:.2f})"
        )

    print("4. Highway collection scaling (random policy)")
    scaling = results["highway_scaling"] = bench_envs.highway_scaling(frames=150 if args.quick else 300)
    for name, rate in scaling["steps_per_s"].items():
        print(f"   {name:<48} {rate:6.1f} steps/s  x{scaling['speedup_vs_1'][name]:.2f}")
    print("   (target >= 1.4x with 2 workers)")

    print("5. batched env throughput (random actions, step_and_maybe_reset)")
    results["env_throughput"] = bench_envs.batched_throughput()
    for row in results["env_throughput"]:
        print(
            f"   {row['env']:<17} batch {row['batch']:>5}: {row['steps_per_s']:>10.0f} steps/s"
            + ("   (target >= 100k)" if row["env"] == "grid pixels" and row["batch"] == 1024 else "")
        )

    results["wall_seconds"] = time.perf_counter() - started
    Path(args.out).write_text(json.dumps(results, indent=2, default=str))
    print(f"\nwrote {args.out} in {results['wall_seconds']:.0f} s")


if __name__ == "__main__":
    main()
