"""Continuous-action fusion per step: the dynamic ContinuousFusedActor (+ DynamicTemperature) against the SAC actor
with the same policy network, by batch size and number of candidates.

Usage: python -m benchmarks.bench_continuous [--repeats 7] [--out benchmarks/continuous.json]
Medians over repeats, one thread; measurements, not tests.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from benchmarks.common import machine_description, median_seconds
from torchrl_fusion.envs import PointNavigationEnv
from torchrl_fusion.envs.registrations import GridCellOneHot
from torchrl_fusion.modules import ContinuousFusedActor, ContinuousIntentLSTM, IntentKeys
from torchrl_fusion.pipeline.sac import make_sac_actor
from torchrl_fusion.transforms import DynamicTemperature


def _inputs(batch: int) -> TensorDict:
    return TensorDict(
        {
            "observation": torch.rand(batch, 4),
            "position": torch.rand(batch, 2) * 10,
            "intent_temperature": torch.ones(batch, 1),
            "accumulated_intent_reward": torch.zeros(batch, 1),
            "last_intent_value": torch.zeros(batch, 1),
            "intent_state": torch.zeros(batch, 64),
            "is_init": torch.zeros(batch, 1, dtype=torch.bool),
        },
        batch_size=[batch],
    )


def per_step_cost(batches=(1, 64, 1024), candidates=(8, 32, 128), repeats=7) -> list[dict]:
    """Milliseconds per step of the SAC actor alone and of the dynamic fused actor, the point navigation's networks
    (the recipe's: a 64 × 64 SAC actor, the intent LSTM on the 100-cell one-hot)."""
    spec = PointNavigationEnv().action_spec
    torch.manual_seed(0)
    sac = make_sac_actor("observation", 4, spec)
    intent = ContinuousIntentLSTM(
        100, 2, action_spec=spec, feature_extractor=GridCellOneHot(10), keys=IntentKeys(observation="position")
    )
    transform = DynamicTemperature(0.05, 0.2)
    rows = []
    for batch in batches:
        td = _inputs(batch)
        inner = 1 if batch >= 1024 else 10

        def run_sac():
            with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
                sac(td.copy())

        t_sac = median_seconds(run_sac, repeats=repeats, inner=inner)
        for k in candidates:
            fused = ContinuousFusedActor(sac.module[0], intent, spec, task_temperature=5.0, num_candidates=k)

            def run_fused():
                with torch.no_grad():
                    out = fused(td.copy())
                    transform._step(out, out.empty())

            t_fused = median_seconds(run_fused, repeats=repeats, inner=inner)
            rows.append(
                {
                    "batch": batch,
                    "candidates": k,
                    "sac_ms": 1e3 * t_sac,
                    "fused_ms": 1e3 * t_fused,
                    "ratio": t_fused / t_sac,
                }
            )
            print(
                f"batch {batch:5d}  K {k:4d}: SAC {1e3 * t_sac:8.3f} ms, fused {1e3 * t_fused:8.3f} ms "
                f"({t_fused / t_sac:.1f}x)"
            )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--out", default=str(Path(__file__).with_name("continuous.json")))
    args = parser.parse_args()
    torch.set_num_threads(1)
    rows = per_step_cost(repeats=args.repeats)
    Path(args.out).write_text(json.dumps({"machine": machine_description(), "per_step": rows}, indent=1) + "\n")
    print(f"{args.out} written")


if __name__ == "__main__":
    main()
