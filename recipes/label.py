"""Recipe: score a run's stored episodes in a browser. Usage: python recipes/label.py [section.key=value ...]

    python recipes/label.py --config-name quickstart label.port=8000     # then open http://127.0.0.1:8000/
    python recipes/train_intent.py --config-name quickstart intent.score_file=runs/quickstart/labels/scores.json

The queue is the intent stage's draw; every score is written at once to ``run.dir/labels/`` (see
:mod:`torchrl_fusion.labelling`).
"""

from torchrl_fusion.labelling import LABEL
from torchrl_fusion.pipeline.cli import stage_main

# hydra.main over the package's configs, running the stage on the validated config; what Hydra itself would call
# from the composed config (its callbacks, logging factories) is checked before Hydra runs.
main = stage_main(LABEL)

if __name__ == "__main__":
    main()
