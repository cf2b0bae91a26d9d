"""Stand-in Q-modules for tests and examples."""

from __future__ import annotations

import torch
from tensordict.nn import TensorDictModule
from tensordict.utils import NestedKey

__all__ = ["linear_q_module", "tabular_q_module"]


def linear_q_module(
    in_features: int,
    num_actions: int,
    out_key: NestedKey,
    *,
    in_key: NestedKey = "observation",
    seed: int = 0,
    scale: float = 1.0,
) -> TensorDictModule:
    """A ``TensorDictModule`` wrapping a seeded ``nn.Linear``: reproducible, picklable action values."""
    generator = torch.Generator().manual_seed(seed)
    linear = torch.nn.Linear(in_features, num_actions)
    with torch.no_grad():
        linear.weight.copy_(torch.randn(linear.weight.shape, generator=generator) * scale)
        linear.bias.copy_(torch.randn(linear.bias.shape, generator=generator) * scale)
    return TensorDictModule(linear, in_keys=[in_key], out_keys=[out_key])


def tabular_q_module(table: torch.Tensor, out_key: NestedKey, *, in_key: NestedKey = "observation") -> TensorDictModule:
    """Action values read from a ``[num_states, num_actions]`` table by a one-hot observation."""
    linear = torch.nn.Linear(table.shape[0], table.shape[1], bias=False)
    with torch.no_grad():
        linear.weight.copy_(table.T)
    return TensorDictModule(linear, in_keys=[in_key], out_keys=[out_key])
