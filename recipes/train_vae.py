"""Recipe `train_vae`: the VAE on the stored frames (pixel observations, intent.features=vae).

Usage: python recipes/train_vae.py [--config-name config|quickstart] [env=grid|pong|highway] [section.key=value ...]
(hydra: `--help` lists the config, `-m` runs a sweep; see torchrl_fusion/pipeline/cli.py).
"""

import hydra

from torchrl_fusion.pipeline.cli import CONFIG_PATH, run_stage


@hydra.main(config_path=CONFIG_PATH, config_name="config", version_base=None)
def main(cfg) -> None:
    run_stage("train_vae", cfg)


if __name__ == "__main__":
    main()
