"""Recipe: the paper's tables.

Usage: python recipes/reproduce.py [reproduce.only=[TABLE,...]] [reproduce.train=true] [reproduce.evaluate=false]
                                   [reproduce.regenerate_trajectories=true]
                                   [backend.name=ray [backend.address=ADDR] [backend.num_cpus=N] [backend.threads=T]]
                                   [section.key=value ...]          (--help lists every setting)

Without ``reproduce.train``: evaluates every run of ``results/manifest.yaml`` from its committed checkpoints and
rewrites ``results/<table>/README.md``. With ``reproduce.train=true``: first trains what a run has no checkpoint for.
With ``reproduce.regenerate_trajectories=true``: collects again the task runs' trajectory storages (not committed),
checked against the committed task checkpoints bit for bit, and does nothing else. With ``backend.name=ray``: the
training stages and the evaluation units run as Ray tasks, on a local Ray instance or on the cluster at
``backend.address`` (``pip install '.[ray]'``); the tables are the same. Every other override
(``evaluate.seeds=10 env.num_workers=8``) is applied to every run's config, checked against the pipeline's schema as a
stage recipe's overrides are. Runs from the repository root (the configs' ``run.dir`` paths are relative to it).
"""

import os
import time
from pathlib import Path

from torchrl_fusion.backends import make_backend
from torchrl_fusion.pipeline.cli import driver_main
from torchrl_fusion.reproduction import regenerate_trajectories, reproduce


def run(settings: dict, overrides: list[str], backend: dict) -> None:
    os.chdir(Path(__file__).resolve().parents[1])
    start = time.perf_counter()
    if settings["regenerate_trajectories"]:
        regenerate_trajectories(settings["only"])
    else:
        reproduce(
            settings["only"],
            train=settings["train"],
            evaluate_runs=settings["evaluate"],
            overrides=overrides,
            backend=make_backend(backend),
        )
    print(f"reproduce: {time.perf_counter() - start:.0f} s")


main = driver_main(run, "reproduce", "reproduce")

if __name__ == "__main__":
    main()
