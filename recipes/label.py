"""Recipe: score a run's stored episodes in a browser. Usage: python recipes/label.py [section.key=value ...]

    python recipes/label.py --config-name quickstart label.port=8000     # then open http://127.0.0.1:8000/
    python recipes/train_intent.py --config-name quickstart intent.score_file=runs/quickstart/labels/scores.json

The queue is the intent stage's draw; every score is written at once to ``run.dir/labels/`` (see
:mod:`torchrl_fusion.labelling`).
"""

import hydra

from torchrl_fusion.pipeline.cli import CONFIG_PATH, run_stage


@hydra.main(config_path=CONFIG_PATH, config_name="config", version_base=None)
def main(cfg) -> None:
    run_stage("label", cfg)


if __name__ == "__main__":
    main()
