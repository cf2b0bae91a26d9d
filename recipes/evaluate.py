"""Recipe `evaluate`: every method of evaluate.methods over evaluate.seeds × evaluate.episodes greedy episodes.

Usage: python recipes/evaluate.py [--config-name config|quickstart] [env=grid|pong|highway] [section.key=value ...]
(hydra: `--help` lists the config, `-m` runs a sweep; see torchrl_fusion/pipeline/cli.py).
"""

from torchrl_fusion.pipeline.cli import stage_main

# hydra.main over the package's configs, running cli.run_stage; what Hydra itself would call from the composed config
# (its callbacks, logging factories) is checked before Hydra runs.
main = stage_main("evaluate")

if __name__ == "__main__":
    main()
