"""``python -m torchrl_fusion <stage> [hydra overrides]``: the recipes from an installed package, from any directory.

Stages: quickstart (config ``quickstart``), train_task, train_vae, train_intent, train_morl, evaluate (config ``config``,
``env=grid|pong|highway``). ``recipes/<stage>.py`` in the repository are the same entry points.

Example: ``python -m torchrl_fusion quickstart run.dir=/tmp/quickstart``
"""

from __future__ import annotations

import sys

__all__ = ["main"]


def main() -> None:
    import hydra

    from torchrl_fusion.pipeline.cli import CONFIG_PATH, STAGES, run_stage

    if len(sys.argv) < 2 or sys.argv[1] not in STAGES:
        print(f"usage: python -m torchrl_fusion {{{','.join(STAGES)}}} [section.key=value ...]", file=sys.stderr)
        sys.exit(2)
    stage = sys.argv.pop(1)
    config_name = "quickstart" if stage == "quickstart" else "config"

    @hydra.main(config_path=CONFIG_PATH, config_name=config_name, version_base=None)
    def run(cfg) -> None:
        run_stage(stage, cfg)

    run()


if __name__ == "__main__":
    main()
