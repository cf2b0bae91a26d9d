"""The committed artefacts: the checkpoints' SHA-256 manifest, and the trajectory storages regenerated from the
committed task policies."""

from __future__ import annotations

import copy
import os
import shutil
from pathlib import Path

from torchrl_fusion._io import sha256_of
from torchrl_fusion.data import resize_trajectories
from torchrl_fusion.pipeline.run import RunDirectory
from torchrl_fusion.pipeline.task import train_task
from torchrl_fusion.reproduction.manifest import RESULTS_DIR, _selected_runs, run_config

__all__ = ["CHECKPOINT_MANIFEST", "checkpoint_digests", "regenerate_trajectories", "write_checkpoint_manifest"]


CHECKPOINT_MANIFEST = "checkpoints.sha256"


def checkpoint_digests(results_dir: str | Path = RESULTS_DIR) -> dict[str, str]:
    """The SHA-256 of every published checkpoint under ``results_dir`` (progress checkpoints excluded), by path
    relative to ``results_dir``: what ``checkpoints.sha256`` lists (``cd results && sha256sum -c checkpoints.sha256``)."""
    results_dir = Path(results_dir)
    return {
        str(path.relative_to(results_dir)): sha256_of(path)
        for path in sorted(results_dir.glob("**/checkpoints/*.pt"))
        if not path.stem.endswith("_progress")
    }


def write_checkpoint_manifest(results_dir: str | Path = RESULTS_DIR) -> Path:
    path = Path(results_dir) / CHECKPOINT_MANIFEST
    path.write_text("".join(f"{digest}  {name}\n" for name, digest in checkpoint_digests(results_dir).items()))
    return path


def regenerate_trajectories(only: list[str] | None = None, results_dir: str | Path = RESULTS_DIR, log=print) -> dict:
    """Collects again the trajectory storage of every task run (a run that trains ``task``) whose committed task
    checkpoint is there but whose ``trajectories/`` is not (a fresh clone: storages are not committed).

    ``train_task`` runs again with the run's config and seed in a scratch directory beside it; its storage is moved
    into the run only when the retrained weights equal the committed ones bit for bit, which shows that the same
    episodes were collected — those the committed intent models and MORL baselines were trained on. Training is
    deterministic for a given CPU and thread count; on another, the weights differ and this is an error naming the
    largest difference (nothing is moved; retrain the tables from scratch with ``reproduce.train=true`` instead).

    Returns ``{"folder/run": stored episodes}``.
    """
    import torch

    results_dir = Path(results_dir)
    regenerated = {}
    for folder, spec in _selected_runs(results_dir, only):
        if "task" not in spec.get("train", []):
            continue
        config, _ = run_config(results_dir, folder, spec)
        run_dir, name = Path(config["run"]["dir"]), f"{folder}/{spec['name']}"
        checkpoint = run_dir / "checkpoints" / "task.pt"
        if (run_dir / "trajectories" / "trajectories.json").exists():
            log(f"[{name}] has its trajectories; nothing to do")
            continue
        if not checkpoint.exists():
            raise FileNotFoundError(
                f"{checkpoint} is missing: train {name} with reproduce.train=true (nothing to regenerate)."
            )
        scratch = run_dir.parent / f".{run_dir.name}.regenerate"
        shutil.rmtree(scratch, ignore_errors=True)
        scratch_config = copy.deepcopy(config)
        scratch_config["run"] = {**config["run"], "dir": str(scratch), "inherit": []}
        log(f"[{name}] collecting its trajectories again in {scratch}")
        train_task(scratch_config)
        committed = torch.load(checkpoint, weights_only=True)["state"]
        again = torch.load(scratch / "checkpoints" / "task.pt", weights_only=True)["state"]
        worst = max(float((committed["actor"][k] - again["actor"][k]).abs().max()) for k in committed["actor"])
        if worst != 0.0 or committed["frames"] != again["frames"]:
            raise RuntimeError(
                f"{name}: the retrained task policy differs from the committed one (largest weight difference {worst:.3g}, "
                f"frames {again['frames']} vs {committed['frames']}), so its episodes are not those the committed models "
                f"were trained on; nothing was moved ({scratch} kept for inspection). This CPU or thread count differs "
                f"from the one that trained it: retrain the tables from scratch (delete their checkpoints, reproduce.train=true)."
            )
        os.replace(scratch / "trajectories", run_dir / "trajectories")
        shutil.rmtree(scratch)
        resize_trajectories(run_dir / "trajectories")
        regenerated[name] = len(RunDirectory(config).open_trajectories())
        log(f"[{name}] {regenerated[name]} episodes, the same as the committed run's (weights equal bit for bit)")
    return regenerated
