"""Optimiser settings and the one optimisation step used by every training loop."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Iterable

import torch
from tensordict import TensorDictBase

from torchrl_fusion._checks import check_positive_float

__all__ = ["OptimConfig", "RUDDER_PAPER", "RUDDER_AUTHORS_CODE", "VAE_PAPER", "make_optimizer", "optimisation_step"]


@dataclass(frozen=True)
class OptimConfig:
    """Adam settings.

    Attributes:
        lr: learning rate.
        weight_decay: Adam's (L2) weight decay.
        grad_clip: maximum global gradient norm; ``None`` for no clipping.
    """

    lr: float
    weight_decay: float = 0.0
    grad_clip: float | None = None

    def __post_init__(self):
        check_positive_float(self.lr, "lr")
        if self.weight_decay < 0:
            raise ValueError(f"weight_decay must be >= 0, got {self.weight_decay}.")
        if self.grad_clip is not None:
            check_positive_float(self.grad_clip, "grad_clip")

    def as_dict(self) -> dict:
        return asdict(self)


RUDDER_PAPER = OptimConfig(lr=1e-4, weight_decay=1e-8, grad_clip=10.0)
"""The intent LSTM's optimiser in the paper's table: Adam, lr 1e-4, weight decay 1e-8, clipping 10."""

RUDDER_AUTHORS_CODE = OptimConfig(lr=1e-3, weight_decay=1e-8, grad_clip=None)
"""The intent LSTM's optimiser in the authors' code: lr 1e-3 and no gradient clipping."""

VAE_PAPER = OptimConfig(lr=1e-3, weight_decay=1e-6, grad_clip=10.0)
"""The VAE's optimiser in the paper's table: Adam, lr 1e-3, weight decay 1e-6, clipping 10."""


def make_optimizer(parameters: Iterable[torch.nn.Parameter], config: OptimConfig) -> torch.optim.Adam:
    """An Adam optimiser over the parameters that require gradients."""
    parameters = [p for p in parameters if p.requires_grad]
    if not parameters:
        raise ValueError("make_optimizer got no parameter that requires a gradient.")
    return torch.optim.Adam(parameters, lr=config.lr, weight_decay=config.weight_decay)


def optimisation_step(
    loss_module: torch.nn.Module, batch: TensorDictBase, optimizer: torch.optim.Optimizer, config: OptimConfig
) -> TensorDictBase:
    """One update: the sum of the ``loss_*`` entries, backward, optional clipping, Adam step.

    Returns the loss module's output, detached, with ``grad_norm`` added when clipping is on.
    """
    losses = loss_module(batch)
    total = sum(value for key, value in losses.items() if key.startswith("loss_"))
    optimizer.zero_grad(set_to_none=True)
    total.backward()
    if config.grad_clip is not None:
        params = [p for group in optimizer.param_groups for p in group["params"]]
        losses.set("grad_norm", torch.nn.utils.clip_grad_norm_(params, config.grad_clip))
    optimizer.step()
    losses.set("loss", total)
    return losses.detach()
