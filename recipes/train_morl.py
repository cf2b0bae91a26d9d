"""Recipe `train_morl`: the MORL baseline, trained offline on the relabelled stored transitions.

Usage: python recipes/train_morl.py [--config-name config|quickstart] [env=grid|pong|highway] [section.key=value ...]
(hydra: `--help` lists the config, `-m` runs a sweep; see torchrl_fusion/pipeline/cli.py).
"""

from torchrl_fusion.pipeline.cli import stage_main
from torchrl_fusion.pipeline.stages import TRAIN_MORL

# hydra.main over the package's configs, running the stage on the validated config; what Hydra itself would call
# from the composed config (its callbacks, logging factories) is checked before Hydra runs.
main = stage_main(TRAIN_MORL)

if __name__ == "__main__":
    main()
