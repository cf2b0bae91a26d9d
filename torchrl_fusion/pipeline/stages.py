"""The pipeline's stages as the recipes run them: each one's function and what it prints.

``recipes/<name>.py`` and ``python -m torchrl_fusion <name>`` run one of these through
:func:`~torchrl_fusion.pipeline.cli.stage_main`; the labelling app's stage is
:data:`torchrl_fusion.labelling.LABEL`.
"""

from __future__ import annotations

import json

from torchrl_fusion.pipeline.cli import Stage
from torchrl_fusion.pipeline.evaluation import evaluate
from torchrl_fusion.pipeline.intent import train_intent, train_vae
from torchrl_fusion.pipeline.morl import train_morl
from torchrl_fusion.pipeline.quickstart import run_pipeline
from torchrl_fusion.pipeline.reporting import fusion_line
from torchrl_fusion.pipeline.task import train_task
from torchrl_fusion.pipeline.verdicts import verdict_block

__all__ = ["EVALUATE", "PIPELINE_STAGES", "QUICKSTART", "TRAIN_INTENT", "TRAIN_MORL", "TRAIN_TASK", "TRAIN_VAE"]


def print_verdict(lines: list[str]) -> None:
    """The verdict lines of :func:`~torchrl_fusion.pipeline.verdicts.verdict_block`, under their heading."""
    if lines:
        print("\nVerdict on this run (95 % t-intervals over seeds):")
        print("\n".join(f"- {line}" for line in lines))


def print_evaluation(config: dict, result: dict) -> None:
    """The results table, the fusion settings with their sources, and the verdict."""
    print(result["table"])
    print(f"\nfusion: {fusion_line(result['fusion'], result['fusion_sources'])}")
    print_verdict(verdict_block(config, result))


def print_quickstart(config: dict, summary: dict) -> None:
    """Where the results went, the table, the fusion settings, the action-value spreads and the verdict."""
    print(
        f"\nResults ({summary['env']}, {config['intent']['mode']} mode) — {config['run']['dir']}/evaluation/results.md:\n"
    )
    print(summary["table"])
    print(f"\nfusion: {summary['fusion']}")
    spreads = {k: round(v, 3) for k, v in summary["spreads"].items()}
    print(f"action-value spreads over legal actions: {json.dumps(spreads)}")
    print_verdict(summary["pattern"])


TRAIN_TASK = Stage("train_task", train_task)
TRAIN_VAE = Stage("train_vae", train_vae)
TRAIN_INTENT = Stage("train_intent", train_intent, reads_episodes=True)
TRAIN_MORL = Stage("train_morl", train_morl, reads_episodes=True)
EVALUATE = Stage("evaluate", evaluate, report=print_evaluation)
QUICKSTART = Stage("quickstart", run_pipeline, report=print_quickstart)
PIPELINE_STAGES = (TRAIN_TASK, TRAIN_VAE, TRAIN_INTENT, TRAIN_MORL, EVALUATE, QUICKSTART)
