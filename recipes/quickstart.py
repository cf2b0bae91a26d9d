"""The quickstart: the whole pipeline on the grid at a small scale, printing the results table.

Usage: python recipes/quickstart.py [section.key=value ...]   (config: torchrl_fusion/configs/quickstart.yaml)
"""

import hydra

from torchrl_fusion.pipeline.cli import CONFIG_PATH, run_stage


@hydra.main(config_path=CONFIG_PATH, config_name="quickstart", version_base=None)
def main(cfg) -> None:
    run_stage("quickstart", cfg)


if __name__ == "__main__":
    main()
