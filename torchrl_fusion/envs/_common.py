"""Pieces shared by the native batched envs: done specs, reset masks, and the step/reset outputs."""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Categorical, Composite


def done_specs(batch_size: torch.Size, device) -> Composite:
    """``done``, ``terminated`` and ``truncated`` boolean specs of shape ``[*batch, 1]``."""
    return Composite(
        {
            k: Categorical(2, (*batch_size, 1), dtype=torch.bool, device=device)
            for k in ("done", "terminated", "truncated")
        },
        shape=batch_size,
    )


def reset_mask(tensordict: TensorDictBase | None, batch_size: torch.Size, device) -> torch.Tensor:
    """The sub-environments to reset: the ``"_reset"`` entry, or all of them."""
    reset = None if tensordict is None else tensordict.get("_reset", None)
    if reset is None:
        return torch.ones(batch_size, dtype=torch.bool, device=device)
    return reset.reshape(batch_size)


def reset_output(observation: dict, batch_size: torch.Size, device) -> TensorDict:
    done = torch.zeros((*batch_size, 1), dtype=torch.bool, device=device)
    return TensorDict(
        {**observation, "done": done, "terminated": done.clone(), "truncated": done.clone()},
        batch_size=batch_size,
        device=device,
    )


def step_output(
    observation: dict,
    reward: torch.Tensor,
    terminated: torch.Tensor,
    truncated: torch.Tensor,
    batch_size: torch.Size,
    device,
) -> TensorDict:
    return TensorDict(
        {
            **observation,
            "reward": reward,
            "done": terminated | truncated,
            "terminated": terminated,
            "truncated": truncated,
        },
        batch_size=batch_size,
        device=device,
    )
