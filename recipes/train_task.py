"""Recipe `train_task`: the task DQN; every complete episode goes to the run's trajectory storage.

Usage: python recipes/train_task.py [--config-name config|quickstart] [env=grid|pong|highway] [section.key=value ...]
(hydra: `--help` lists the config, `-m` runs a sweep; see torchrl_fusion/pipeline/cli.py).
"""

import hydra

from torchrl_fusion.pipeline.cli import CONFIG_PATH, run_stage


@hydra.main(config_path=CONFIG_PATH, config_name="config", version_base=None)
def main(cfg) -> None:
    run_stage("train_task", cfg)


if __name__ == "__main__":
    main()
