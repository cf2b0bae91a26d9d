"""Command-line entry of the recipes: ``--config NAME`` plus ``section.key=value`` overrides."""
from __future__ import annotations

import argparse
import json
import sys
import time

from torchrl_fusion.pipeline.config import load_config

STAGES = ("train_task", "train_vae", "train_intent", "train_morl", "evaluate", "quickstart")


def main(stage: str, argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(prog=f"recipes/{stage}.py", description=f"torchrl_fusion recipe: {stage}")
    parser.add_argument("--config", default="quickstart" if stage == "quickstart" else "grid",
                        help="a config in recipes/configs (grid, pong, highway, quickstart) or a YAML path")
    parser.add_argument("overrides", nargs="*", help="section.key=value overrides, e.g. task.total_frames=20000")
    args = parser.parse_args(argv)
    config = load_config(args.config, args.overrides)
    start = time.perf_counter()
    if stage == "quickstart":
        from torchrl_fusion.pipeline.quickstart import run_pipeline

        summary = run_pipeline(config)
        print(f"\nResults ({config['env']['name']}, {config['intent']['mode']} mode) — {config['run']['dir']}/evaluation/results.md:\n")
        print(summary["table"])
        print(f"\naction-value spreads over legal actions: {json.dumps({k: round(v, 3) for k, v in summary['spreads'].items()})}")
        print(f"total {time.perf_counter() - start:.0f} s")
        return summary
    from torchrl_fusion.pipeline import evaluation, intent, morl, task

    function = {"train_task": task.train_task, "train_vae": intent.train_vae, "train_intent": intent.train_intent,
                "train_morl": morl.train_morl, "evaluate": evaluation.evaluate}[stage]
    result = function(config)
    if stage == "evaluate":
        print(result["table"])
    else:
        print(json.dumps(result, indent=2, default=float))
    print(f"{stage}: {time.perf_counter() - start:.0f} s", file=sys.stderr)
    return result
