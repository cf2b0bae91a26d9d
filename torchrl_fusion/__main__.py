"""``python -m torchrl_fusion <stage> [hydra overrides]``: the recipes from an installed package, from any directory.

Stages: quickstart (config ``quickstart``), train_task, train_vae, train_intent, train_morl, evaluate (config ``config``,
``env=grid|pong|highway``). ``recipes/<stage>.py`` in the repository are the same entry points.

Example: ``python -m torchrl_fusion quickstart run.dir=/tmp/quickstart``
"""

from __future__ import annotations

import sys

__all__ = ["main"]


def main() -> None:
    from torchrl_fusion.pipeline.cli import STAGES, stage_main

    if len(sys.argv) < 2 or sys.argv[1] not in STAGES:
        given = repr(sys.argv[1]) if len(sys.argv) > 1 else "none"
        print(
            f"error: the first argument is the stage (got {given}): python -m torchrl_fusion "
            f"{{{','.join(STAGES)}}} [section.key=value ...]",
            file=sys.stderr,
        )
        sys.exit(2)
    stage = sys.argv.pop(1)
    stage_main(stage, config_name="quickstart" if stage == "quickstart" else "config")()


if __name__ == "__main__":
    main()
