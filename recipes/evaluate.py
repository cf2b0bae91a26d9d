"""Recipe `evaluate`: every method of evaluate.methods over evaluate.seeds × evaluate.episodes greedy episodes.

Usage: python recipes/evaluate.py [--config-name config|quickstart] [env=grid|pong|highway] [section.key=value ...]
(hydra: `--help` lists the config, `-m` runs a sweep; see torchrl_fusion/pipeline/cli.py).
"""

import hydra

from torchrl_fusion.pipeline.cli import CONFIG_PATH, run_stage


@hydra.main(config_path=CONFIG_PATH, config_name="config", version_base=None)
def main(cfg) -> None:
    run_stage("evaluate", cfg)


if __name__ == "__main__":
    main()
