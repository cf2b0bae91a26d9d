"""The whole pipeline in one call: task DQN → (VAE) → intent model → MORL → evaluation table."""

from __future__ import annotations

import time

from torchrl_fusion.pipeline.evaluation import evaluate
from torchrl_fusion.pipeline.factories import uses_vae
from torchrl_fusion.pipeline.intent import train_intent, train_vae
from torchrl_fusion.pipeline.morl import train_morl
from torchrl_fusion.pipeline.reporting import fusion_line
from torchrl_fusion.pipeline.task import train_task

__all__ = ["run_pipeline"]


def run_pipeline(config: dict, log=print) -> dict:
    """Runs every stage on ``config`` in order and returns each stage's summary and wall time."""
    stages = [("train_task", train_task)]
    if uses_vae(config):
        stages.append(("train_vae", train_vae))
    stages += [("train_intent", train_intent)]
    if "morl" in config["evaluate"]["methods"]:
        stages.append(("train_morl", train_morl))
    stages.append(("evaluate", evaluate))
    from torchrl_fusion.pipeline.factories import registration

    summary = {"env": registration(config).name}
    for name, stage in stages:
        start = time.perf_counter()
        result = stage(config)
        elapsed = time.perf_counter() - start
        summary[name] = {
            "seconds": elapsed,
            **({k: v for k, v in result.items() if k != "table"} if name != "evaluate" else {}),
        }
        log(f"[{name}] {elapsed:.1f} s" + ("" if name == "evaluate" else f"  {_short(result)}"))
        if name == "evaluate":
            summary["table"] = result["table"]
            summary["spreads"] = result["spreads"]
            summary["fusion"] = fusion_line(result["fusion"], result["fusion_sources"])
            from torchrl_fusion.pipeline.verdicts import verdict_block

            summary["pattern"] = verdict_block(config, result)
    return summary


def _short(result: dict) -> str:
    return ", ".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}" for k, v in result.items())
