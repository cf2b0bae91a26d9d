"""Recipe: the paper's tables. Usage: python recipes/reproduce.py [--only TABLE ...] [--train] [--no-evaluate] [--set KEY=VALUE ...]
                                                              [--backend local|ray [--address ADDR] [--num-cpus N]]
                                                              [--regenerate-trajectories]

Without ``--train``: evaluates every run of ``results/manifest.yaml`` from its committed checkpoints and rewrites
``results/<table>/README.md``. With ``--train``: first trains what a run has no checkpoint for.
With ``--regenerate-trajectories``: collects again the task runs' trajectory storages (not committed), checked against
the committed task checkpoints bit for bit, and does nothing else. Runs from the repository root (the configs'
``run.dir`` paths are relative to it). With ``--backend ray``: the training stages and the evaluation units run as Ray
tasks, on a local Ray instance or on the cluster at ``--address`` (``pip install '.[ray]'``); the tables are the same.
"""

import argparse
import os
import time
from pathlib import Path

from torchrl_fusion.backends import make_backend
from torchrl_fusion.pipeline.cli import recipe_main
from torchrl_fusion.reproduction import regenerate_trajectories, reproduce


def main() -> None:
    parser = argparse.ArgumentParser(prog="recipes/reproduce.py", description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="+", help="table folders of results/ (or FOLDER/RUN) to process (default: all)")
    parser.add_argument("--train", action="store_true", help="train the stages a run has no checkpoint for")
    parser.add_argument(
        "--set",
        nargs="+",
        default=[],
        metavar="SECTION.KEY=VALUE",
        help="overrides for every run, e.g. evaluate.seeds=10 evaluate.episodes=300 env.num_workers=8",
    )
    parser.add_argument(
        "--no-evaluate",
        action="store_true",
        help="do not evaluate: with --train, train only; alone, rewrite the tables from the last evaluations",
    )
    parser.add_argument(
        "--regenerate-trajectories",
        action="store_true",
        help="collect the task runs' trajectory storages again (checked against the committed checkpoints)",
    )
    parser.add_argument("--backend", choices=("local", "ray"), default="local", help="where the units run")
    parser.add_argument("--address", help="ray: a running cluster's address (default: start a local Ray instance)")
    parser.add_argument("--num-cpus", type=int, help="ray, local instance: CPUs it may use (default: all)")
    parser.add_argument("--max-retries", type=int, default=3, help="ray: runs again a unit whose worker died")
    parser.add_argument(
        "--threads", type=int, help="ray: torch threads per unit (default: this process's, as a local run uses)"
    )
    args = parser.parse_args()
    os.chdir(Path(__file__).resolve().parents[1])
    start = time.perf_counter()
    if args.regenerate_trajectories:
        regenerate_trajectories(args.only)
    else:
        backend = make_backend(
            {
                "name": args.backend,
                "address": args.address,
                "num_cpus": args.num_cpus,
                "max_retries": args.max_retries,
                "threads": args.threads,
            }
        )
        reproduce(args.only, train=args.train, evaluate_runs=not args.no_evaluate, overrides=args.set, backend=backend)
    print(f"reproduce: {time.perf_counter() - start:.0f} s")


if __name__ == "__main__":
    recipe_main(main)
