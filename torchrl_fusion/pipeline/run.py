"""Run directories: the config, checkpoints and logs of one pipeline run."""

from __future__ import annotations

import contextlib
import fcntl
import functools
import os
import random
from pathlib import Path

import numpy as np
import torch
from torchrl.record.loggers.csv import CSVLogger

import torchrl_fusion
from torchrl_fusion.pipeline.config import ConfigError, save_config

__all__ = [
    "RunDirectory",
    "RunDirectoryInUse",
    "config_changes",
    "env_interface",
    "load_state_dict_checked",
    "locked_stage",
    "seed_everything",
]

# Settings that change how a stage is run, checkpointed or logged, not what it learns.
OPERATIONAL_KEYS = frozenset({"resume", "checkpoint_every", "eval_every", "eval_episodes"})


def config_changes(saved: dict, current: dict, section: str, ignored=OPERATIONAL_KEYS) -> list[str]:
    """The keys of ``section`` whose values differ between two configs (``ignored`` keys left out)."""
    a = {k: v for k, v in saved.get(section, {}).items() if k not in ignored}
    b = {k: v for k, v in current.get(section, {}).items() if k not in ignored}
    return sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))


def env_interface(config: dict) -> dict:
    """What a checkpoint needs from its environment: the env, the observation the networks read, the action count."""
    from torchrl_fusion.pipeline.factories import registration

    reg = registration(config).probe()
    key = reg.observation_key
    return {"env": reg.name, "observation": key if isinstance(key, str) else list(key), "num_actions": reg.num_actions}


def load_state_dict_checked(module: torch.nn.Module, state: dict, what: str) -> None:
    """``module.load_state_dict(state)``, with an error naming the entry and both shapes on a mismatch."""
    own = module.state_dict()
    missing = sorted(set(own) - set(state))
    unexpected = sorted(set(state) - set(own))
    if missing or unexpected:
        raise ValueError(
            f"the {what} checkpoint does not fit this model: missing entries {missing[:5]}, unexpected entries "
            f"{unexpected[:5]} — was it trained with another config (network, features, observation)?"
        )
    for key, value in state.items():
        if own[key].shape != value.shape:
            raise ValueError(
                f"the {what} checkpoint does not fit this model: {key!r} has shape {tuple(value.shape)} in the "
                f"checkpoint but {tuple(own[key].shape)} in the model built from the current config."
            )
    module.load_state_dict(state)


def _first_non_finite(value, where: str = "state") -> str | None:
    """The path of the first floating-point tensor in a nested state with a NaN or Inf entry, or None."""
    if isinstance(value, torch.Tensor):
        return where if value.is_floating_point() and not bool(torch.isfinite(value).all()) else None
    if isinstance(value, dict):
        items = value.items()
    elif isinstance(value, (list, tuple)):
        items = enumerate(value)
    else:
        return None
    for key, item in items:
        found = _first_non_finite(item, f"{where}[{key!r}]")
        if found is not None:
            return found
    return None


class RunDirectoryInUse(RuntimeError):
    """Another process holds the stage's lock on this run directory (see :meth:`RunDirectory.lock`)."""


class CheckpointDamaged(ValueError):
    """A checkpoint file that does not load, or is another stage's (the message names the file)."""


def locked_stage(stage: str):
    """Decorates a stage function ``f(config, ...)``: it runs holding :meth:`RunDirectory.lock` for ``stage``."""

    def decorate(function):
        @functools.wraps(function)
        def run(config: dict, *args, **kwargs):
            with RunDirectory(config).lock(stage):
                return function(config, *args, **kwargs)

        return run

    return decorate


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


class RunDirectory:
    """``<run.dir>/``: ``config.yaml``, ``checkpoints/<stage>.pt``, ``trajectories/``, ``logs/<stage>/``, ``evaluation/``.

    Every stage of a pipeline run reads and writes the same directory, so the stages chain by path.
    ``run.inherit`` (a list of other run directories) lets a run start from another run's results: a checkpoint
    or trajectory storage this directory does not hold is read from the first inherited directory that does.
    So several intent models (one per user wish) share one task policy and its stored trajectories, and a
    sweep over fusion settings reuses a trained intent model. Writes always go to ``run.dir``.
    """

    def __init__(self, config: dict) -> None:
        self.config = config
        self.path = Path(config["run"]["dir"])
        inherit = config["run"]["inherit"] or []
        if isinstance(inherit, str) or not all(isinstance(p, str) for p in inherit):
            raise ValueError(f"run.inherit must be a list of run directories, got {inherit!r}.")
        self.inherit = [Path(p) for p in inherit]
        for path in self.inherit:
            if not path.is_dir():
                raise FileNotFoundError(f"run.inherit names {path}, which is not a directory (run that stage first).")
        for sub in ("checkpoints", "logs"):
            (self.path / sub).mkdir(parents=True, exist_ok=True)

    def _resolve(self, relative: str) -> Path:
        """``run.dir/relative`` if it exists, else the first inherited directory's that exists, else ``run.dir``'s."""
        for root in (self.path, *self.inherit):
            if (root / relative).exists():
                return root / relative
        return self.path / relative

    @property
    def own_trajectories(self) -> Path:
        """Where this run writes its trajectory storage (``train_task``)."""
        return self.path / "trajectories"

    @property
    def trajectories(self) -> Path:
        """The trajectory storage this run reads: its own, or an inherited run's."""
        return self._resolve("trajectories/trajectories.json").parent

    def open_trajectories(self):
        """The trajectory storage this run reads; an inherited run's is opened read-only (writes go to run.dir only).

        Raises:
            FileNotFoundError: there is no storage, or it holds no committed episode yet (``train_task`` is writing
                its first batch, or was stopped before it): the message says which.
        """
        from torchrl_fusion.data import TrajectoryStorage

        storage = TrajectoryStorage.load(self.trajectories, writable=self.trajectories == self.own_trajectories)
        if len(storage) == 0:
            raise FileNotFoundError(
                f"the trajectory storage {self.trajectories} holds no committed episode yet: train_task is writing its "
                f"first batch, or was stopped before it. Run (or wait for) train_task, then try again."
            )
        return storage

    @contextlib.contextmanager
    def lock(self, stage: str):
        """Holds ``run.dir/.<stage>.lock`` (``fcntl.flock``) while a stage writes: a second process running the same
        stage on the same run directory fails at once, naming the holder, instead of tearing its files."""
        path = self.path / f".{stage}.lock"
        handle = open(path, "a+")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.seek(0)
            holder = handle.read().strip() or "another process"
            handle.close()
            raise RunDirectoryInUse(
                f"{self.path} is in use by {holder} (stage {stage!r}); wait for it, or use another run.dir."
            ) from None
        try:
            handle.seek(0)
            handle.truncate()
            handle.write(f"pid {os.getpid()}")
            handle.flush()
            yield
        finally:
            handle.truncate(0)
            fcntl.flock(handle, fcntl.LOCK_UN)
            handle.close()

    @property
    def evaluation(self) -> Path:
        path = self.path / "evaluation"
        path.mkdir(exist_ok=True)
        return path

    def save_config(self, stage: str) -> None:
        save_config(self.config, self.path / f"config_{stage}.yaml")

    def logger(self, stage: str):
        """The torchrl logger named by ``run.logger``: ``csv`` (default), ``tensorboard`` or ``wandb`` when installed."""
        backend = self.config["run"]["logger"]
        if backend == "csv":
            # Built directly: get_logger("csv") insists on mp4 videos, which need torchcodec.
            return CSVLogger(exp_name=stage, log_dir=str(self.path / "logs"), video_format="pt")
        from torchrl.record.loggers import get_logger

        return get_logger(backend, logger_name=str(self.path / "logs"), experiment_name=stage)

    def checkpoint_path(self, stage: str) -> Path:
        return self.path / "checkpoints" / f"{stage}.pt"

    def save_checkpoint(self, stage: str, state: dict) -> Path:
        """Writes ``state`` with the config, the library version and the env's interface, atomically (tmp + rename).

        A state holding a non-finite tensor (weights or optimiser moments gone NaN / Inf, e.g. trained on a broken
        score) is refused with a ``ValueError`` naming the entry, and the checkpoint already on disk is kept.
        """
        bad = _first_non_finite(state)
        if bad is not None:
            raise ValueError(
                f"the {stage!r} stage produced a non-finite {bad}; not saved (the previous "
                f"{self.checkpoint_path(stage).name}, if any, is kept). Check its inputs and settings."
            )
        path = self.checkpoint_path(stage)
        payload = {
            "state": state,
            "config": self.config,
            "version": torchrl_fusion.__version__,
            "stage": stage,
            "env_interface": env_interface(self.config),
        }
        tmp = path.with_suffix(f".pt.{os.getpid()}.tmp")  # unique per process: two writers never share a temporary
        torch.save(payload, tmp)
        os.replace(tmp, path)
        return path

    def find_checkpoint(self, stage: str) -> Path | None:
        """The checkpoint of ``stage`` this run reads (its own, else an inherited run's), or None."""
        path = self._resolve(f"checkpoints/{stage}.pt")
        return path if path.exists() else None

    def load_checkpoint(self, stage: str, with_config: bool = False) -> dict:
        """The saved state of ``stage`` (with ``with_config=True``: the whole payload, config and version included).

        Looks in ``run.dir``, then in each ``run.inherit`` directory.
        """
        path = self.find_checkpoint(stage)
        if path is None:
            searched = ", ".join(str(root / "checkpoints") for root in (self.path, *self.inherit))
            raise FileNotFoundError(f"no {stage!r} checkpoint in {searched}; run the {stage!r} stage first.")
        try:
            # weights_only: tensors, containers and numbers only — a checkpoint is never a way to run code.
            payload = torch.load(path, weights_only=True)
        except Exception as err:  # a truncated or foreign file
            reason = " ".join(str(err).split())[:200]
            raise CheckpointDamaged(
                f"{path} is not a readable torchrl_fusion checkpoint ({type(err).__name__}: {reason}); retrain "
                f"the {stage!r} stage or restore the file."
            ) from None
        if not isinstance(payload, dict) or payload.get("stage") != stage:
            raise CheckpointDamaged(f"{path} is not a {stage!r} checkpoint.")
        payload.setdefault("config", {})
        saved, current = payload.get("env_interface"), env_interface(self.config)
        if saved is not None and saved != current:
            raise ValueError(f"{path} was trained for {saved} but the current config describes {current}.")
        return payload if with_config else payload["state"]

    def finished(self, stage: str, sections: tuple[str, ...]) -> dict | None:
        """The saved summary of ``stage`` when its checkpoint — ``run.dir``'s own, else an inherited run's
        (``run.inherit``) — was trained with the same ``sections`` of the config (an inherited one with the same
        ``env`` too), and ``<stage>.resume`` is not false; else None (the stage runs). The summary's ``"from"``
        names the run directory that holds it."""
        if not self.config[stage].get("resume", True):
            return None
        own = self.checkpoint_path(stage).exists()
        path = self.checkpoint_path(stage) if own else self.find_checkpoint(stage)
        if path is None:
            return None
        payload = self.load_checkpoint(stage, with_config=True)
        compared = sections if own else (*sections, "env")
        if any(
            config_changes(payload["config"], self.config, section, (*OPERATIONAL_KEYS, "num_workers"))
            for section in compared
        ):
            if not own:
                print(
                    f"[train_{stage}] the inherited checkpoint {path} was trained with other settings; "
                    f"training this run's own in {self.path}."
                )
            return None
        return {**payload["state"].get("summary", {}), "resumed": True, "from": str(path.parents[1])}

    def load_trained(self, stage: str) -> dict:
        """The state of a finished ``stage``, checked against the current config's ``stage`` section.

        A checkpoint read from an inherited run must have been trained with the settings this run asks for
        (a MORL sweep over α must not silently evaluate the parent's α).
        """
        payload = self.load_checkpoint(stage, with_config=True)
        changed = config_changes(payload["config"], self.config, stage)
        if changed:
            raise ConfigError(
                f"{self.find_checkpoint(stage)} was trained with a different {stage!r} config (changed: {changed}); "
                f"train this run's own {stage!r} stage, or use the checkpoint's settings."
            )
        return payload["state"]
