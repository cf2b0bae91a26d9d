"""A run's stored episodes (and their scores) for other offline-RL tools: a local Minari dataset, or a torchrl replay
buffer saved with ``dumps`` whose ``SliceSampler`` draws slices of episodes (:mod:`torchrl_fusion.interop`).

Usage (from the repository root; the run's own config, ``config_task.yaml``, names its environment):
    python recipes/export_episodes.py runs/quickstart minari fusion/grid-quickstart-v0 [--root DIR] [--scores NAME]
    python recipes/export_episodes.py runs/quickstart replay_buffer exports/grid_buffer [--scores NAME]

``--scores`` picks the score set exported with the episodes (``"<mode>_<feedback>"`` as the intent stage names the
simulated human's, ``"user"`` for a score file's, ``"imported"`` for scores that came with imported episodes); every
episode must have one. Minari datasets go to ``--root`` (default: Minari's own, ``$MINARI_DATASETS_PATH`` or
``~/.minari/datasets``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import yaml

from torchrl_fusion.data import TrajectoryStorage
from torchrl_fusion.interop import export_minari, export_replay_buffer
from torchrl_fusion.pipeline import validate
from torchrl_fusion.pipeline.cli import recipe_main
from torchrl_fusion.pipeline.factories import registration


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("format", choices=["minari", "replay_buffer"])
    parser.add_argument("target", help="the Minari dataset id, or the replay buffer's directory")
    parser.add_argument("--root", type=Path, default=None, help="the Minari datasets directory")
    parser.add_argument("--scores", default=None, help="the score set to export (default: the only one, if any)")
    args = parser.parse_args()
    config_file = args.run_dir / "config_task.yaml"
    if not config_file.exists():
        parser.error(f"{config_file} is missing: {args.run_dir} is not a run directory whose task stage ran.")
    config = validate(yaml.safe_load(config_file.read_text()))
    storage = TrajectoryStorage.load(args.run_dir / "trajectories", writable=False)
    names = storage.score_names if args.scores is None else [args.scores]
    if args.scores is None and len(names) > 1:
        parser.error(f"the storage holds the score sets {names}: choose one with --scores.")
    score_name = names[0] if names else "score"
    if args.format == "minari":
        dataset = export_minari(storage, registration(config), args.target, args.root, score_name=score_name)
        print(
            f"wrote {dataset.total_episodes} episodes ({dataset.total_steps} steps) to the Minari dataset {args.target}"
        )
    else:
        buffer = export_replay_buffer(storage, args.target, score_name=score_name)
        print(f"wrote {len(buffer)} steps of {len(storage)} episodes to {args.target} (ReplayBuffer.dumps)")


if __name__ == "__main__":
    recipe_main(main)
