"""``python -m torchrl_fusion <stage> [hydra overrides]``: the recipes from an installed package, from any directory.

Stages: quickstart (config ``quickstart``), train_task, train_vae, train_intent, train_morl, evaluate, label (config
``config``, ``env=grid|pong|highway``). ``recipes/<stage>.py`` in the repository are the same entry points.

Example: ``python -m torchrl_fusion quickstart run.dir=/tmp/quickstart``
"""

from __future__ import annotations

import sys

__all__ = ["main"]


def main() -> None:
    from torchrl_fusion.labelling import LABEL
    from torchrl_fusion.pipeline.cli import stage_main
    from torchrl_fusion.pipeline.stages import PIPELINE_STAGES

    stages = {stage.name: stage for stage in (*PIPELINE_STAGES, LABEL)}
    if len(sys.argv) < 2 or sys.argv[1] not in stages:
        given = repr(sys.argv[1]) if len(sys.argv) > 1 else "none"
        print(
            f"error: the first argument is the stage (got {given}): python -m torchrl_fusion "
            f"{{{','.join(stages)}}} [section.key=value ...]",
            file=sys.stderr,
        )
        sys.exit(2)
    stage = sys.argv.pop(1)
    stage_main(stages[stage], config_name="quickstart" if stage == "quickstart" else "config")()


if __name__ == "__main__":
    main()
