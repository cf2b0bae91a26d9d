"""Optimiser settings and the one optimisation step used by every training loop."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Iterable

import torch
from tensordict import TensorDictBase

from torchrl_fusion._checks import check_positive_float

__all__ = [
    "HeldOut",
    "OptimConfig",
    "RUDDER_PAPER",
    "RUDDER_AUTHORS_CODE",
    "VAE_PAPER",
    "held_out_loss",
    "make_optimizer",
    "optimisation_step",
]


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
    total = _summed(losses)
    optimizer.zero_grad(set_to_none=True)
    total.backward()
    if config.grad_clip is not None:
        params = [p for group in optimizer.param_groups for p in group["params"]]
        losses.set("grad_norm", torch.nn.utils.clip_grad_norm_(params, config.grad_clip))
    optimizer.step()
    losses.set("loss", total)
    return losses.detach()


def _summed(losses: TensorDictBase) -> torch.Tensor:
    return sum(value for key, value in losses.items() if key.startswith("loss_"))


def held_out_loss(loss_module: torch.nn.Module, batch: TensorDictBase) -> float:
    """The loss :func:`optimisation_step` minimises (the sum of the ``loss_*`` entries), on ``batch``, without a
    gradient."""
    with torch.no_grad():
        return float(_summed(loss_module(batch)))


@dataclass(frozen=True)
class HeldOut:
    """Early stopping on held-out labelled examples: ``fraction`` of them (at least one, and at least one left to
    train on) are kept out of training, the training loss is measured on them every ``every`` updates and after the
    last, and the weights at its lowest are the ones kept.

    Labels a model can fit one by one — a few hundred scored episodes, some of them wrong — are memorised late in
    training; the loss on examples it never saw tells when that starts, from the stored data alone.

    Args:
        fraction (float, optional): the share held out, in (0, 1). Defaults to ``0.2``.
        every (int, optional): updates between two measurements. Defaults to ``100``.
        criterion (str, optional): what is measured on them: ``"loss"`` (the training loss, the default) or
            ``"ranking"`` (how well the model's predicted episode returns rank the held-out scores, Spearman's ρ:
            what fusion reads is the order of the values, and noisy labels keep it in expectation while their loss
            stops falling early).

    Examples:
        >>> train, held = HeldOut(fraction=0.25).split(8, torch.Generator().manual_seed(0))
        >>> len(train), len(held), sorted(train.tolist() + held.tolist()) == list(range(8))
        (6, 2, True)
    """

    fraction: float = 0.2
    every: int = 100
    criterion: str = "loss"

    def __post_init__(self):
        if self.criterion not in ("loss", "ranking"):
            raise ValueError(f"criterion must be 'loss' or 'ranking', got {self.criterion!r}.")
        if not 0.0 < float(self.fraction) < 1.0:
            raise ValueError(f"fraction must lie in (0, 1), got {self.fraction}.")
        if int(self.every) != self.every or self.every < 1:
            raise ValueError(f"every must be an integer >= 1, got {self.every}.")

    def split(self, count: int, generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
        """Indices ``(train, held_out)`` of ``count`` examples, a random split drawn from ``generator``."""
        if count < 2:
            raise ValueError(f"holding examples out needs at least 2 of them, got {count}.")
        held = min(max(1, round(self.fraction * count)), count - 1)
        order = torch.randperm(count, generator=generator)
        return order[held:].sort().values, order[:held].sort().values
