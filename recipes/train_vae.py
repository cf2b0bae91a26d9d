"""Recipe `train_vae`: the VAE on the stored frames (pixel observations, intent.features=vae).

Usage: python recipes/train_vae.py [--config-name config|quickstart] [env=grid|pong|highway] [section.key=value ...]
(hydra: `--help` lists the config, `-m` runs a sweep; see torchrl_fusion/pipeline/cli.py).
"""

from torchrl_fusion.pipeline.cli import stage_main
from torchrl_fusion.pipeline.stages import TRAIN_VAE

# hydra.main over the package's configs, running the stage on the validated config; what Hydra itself would call
# from the composed config (its callbacks, logging factories) is checked before Hydra runs.
main = stage_main(TRAIN_VAE)

if __name__ == "__main__":
    main()
