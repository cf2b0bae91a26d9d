"""Run directories: the config, checkpoints and logs of one pipeline run."""
from __future__ import annotations

import os
import random
from pathlib import Path

import numpy as np
import torch
from torchrl.record.loggers.csv import CSVLogger

import torchrl_fusion
from torchrl_fusion.pipeline.config import save_config

__all__ = ["RunDirectory", "env_interface", "load_state_dict_checked", "seed_everything"]


def env_interface(config: dict) -> dict:
    """What a checkpoint needs from its environment: the env, the observation the networks read, the action count."""
    from torchrl_fusion.pipeline.factories import NUM_ACTIONS, observation_key

    return {"env": config["env"]["name"], "observation": observation_key(config), "num_actions": NUM_ACTIONS[config["env"]["name"]]}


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


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


class RunDirectory:
    """``<run.dir>/``: ``config.yaml``, ``checkpoints/<stage>.pt``, ``trajectories/``, ``logs/<stage>/``, ``evaluation/``.

    Every stage of a pipeline run reads and writes the same directory, so the stages chain by path.
    """

    def __init__(self, config: dict) -> None:
        self.config = config
        self.path = Path(config["run"]["dir"])
        for sub in ("checkpoints", "logs"):
            (self.path / sub).mkdir(parents=True, exist_ok=True)

    @property
    def trajectories(self) -> Path:
        return self.path / "trajectories"

    @property
    def evaluation(self) -> Path:
        path = self.path / "evaluation"
        path.mkdir(exist_ok=True)
        return path

    def save_config(self, stage: str) -> None:
        save_config(self.config, self.path / f"config_{stage}.yaml")

    def logger(self, stage: str):
        """The torchrl logger named by ``run.logger``: ``csv`` (default), ``tensorboard`` or ``wandb`` when installed."""
        backend = self.config["run"].get("logger", "csv")
        if backend == "csv":
            # Built directly: get_logger("csv") insists on mp4 videos, which need torchcodec.
            return CSVLogger(exp_name=stage, log_dir=str(self.path / "logs"), video_format="pt")
        from torchrl.record.loggers import get_logger

        return get_logger(backend, logger_name=str(self.path / "logs"), experiment_name=stage)

    def checkpoint_path(self, stage: str) -> Path:
        return self.path / "checkpoints" / f"{stage}.pt"

    def save_checkpoint(self, stage: str, state: dict) -> Path:
        """Writes ``state`` with the config, the library version and the env's interface, atomically (tmp + rename)."""
        path = self.checkpoint_path(stage)
        payload = {"state": state, "config": self.config, "version": torchrl_fusion.__version__, "stage": stage,
                   "env_interface": env_interface(self.config)}
        tmp = path.with_suffix(".pt.tmp")
        torch.save(payload, tmp)
        os.replace(tmp, path)
        return path

    def load_checkpoint(self, stage: str, with_config: bool = False) -> dict:
        """The saved state of ``stage`` (with ``with_config=True``: the whole payload, config and version included)."""
        path = self.checkpoint_path(stage)
        if not path.exists():
            raise FileNotFoundError(f"no {stage!r} checkpoint at {path}; run the {stage!r} stage first.")
        try:
            payload = torch.load(path, weights_only=False)
        except Exception as err:  # a truncated or foreign file
            raise ValueError(f"{path} is not a readable torchrl_fusion checkpoint ({type(err).__name__}: {err}).") from None
        if not isinstance(payload, dict) or payload.get("stage") != stage:
            raise ValueError(f"{path} is not a {stage!r} checkpoint.")
        saved, current = payload.get("env_interface"), env_interface(self.config)
        if saved is not None and saved != current:
            raise ValueError(f"{path} was trained for {saved} but the current config describes {current}.")
        return payload if with_config else payload["state"]
