"""Recipe `train_morl`: the MORL baseline, trained offline on the relabelled stored transitions.

Usage: python recipes/train_morl.py [--config-name config|quickstart] [env=grid|pong|highway] [section.key=value ...]
(hydra: `--help` lists the config, `-m` runs a sweep; see torchrl_fusion/pipeline/cli.py).
"""

import hydra

from torchrl_fusion.pipeline.cli import CONFIG_PATH, run_stage


@hydra.main(config_path=CONFIG_PATH, config_name="config", version_base=None)
def main(cfg) -> None:
    run_stage("train_morl", cfg)


if __name__ == "__main__":
    main()
