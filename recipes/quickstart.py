"""The quickstart: the whole pipeline on the grid at a small scale, printing the results table.

Usage: python recipes/quickstart.py [section.key=value ...]   (config: torchrl_fusion/configs/quickstart.yaml)
"""

from torchrl_fusion.pipeline.cli import stage_main
from torchrl_fusion.pipeline.stages import QUICKSTART

# hydra.main over the package's configs, running the stage on the validated config; what Hydra itself would call
# from the composed config (its callbacks, logging factories) is checked before Hydra runs.
main = stage_main(QUICKSTART, config_name="quickstart")

if __name__ == "__main__":
    main()
