"""Action encoding and FiLM conditioning of the state on the action (paper §3.2, appendix B)."""

from __future__ import annotations

import torch
from torch import nn

__all__ = ["action_encoding_size", "repeated_one_hot", "FiLM"]


def action_encoding_size(num_features: int, num_actions: int) -> int:
    """``round(F / n) · n``: the size of the repeated one-hot, close to the state size ``F``.

    At least ``n`` (one repetition), so that a state smaller than the action count still gets a
    one-hot. Highway: ``F = 26``, ``n = 5`` gives 25.
    """
    return max(1, round(num_features / num_actions)) * num_actions


def repeated_one_hot(action: torch.Tensor, num_actions: int, num_features: int) -> torch.Tensor:
    """Encodes action indices as a one-hot whose every entry is repeated ``round(F / n)`` times.

    Action ``i`` sets the block of positions ``[i·k, (i+1)·k)`` (``k = round(F/n)``) to 1, as in the
    paper's "one filling in the corresponding 5 positions of the action".

    Examples:
        >>> repeated_one_hot(torch.tensor([1]), num_actions=3, num_features=6)
        tensor([[0., 0., 1., 1., 0., 0.]])
    """
    repeats = action_encoding_size(num_features, num_actions) // num_actions
    one_hot = nn.functional.one_hot(action.long(), num_actions).to(torch.get_default_dtype())
    return one_hot.repeat_interleave(repeats, dim=-1)


class FiLM(nn.Module):
    """Feature-wise linear modulation of the state by the action: ``x = γ(e) ⊙ s + β(e)``.

    Args:
        num_features (int): size ``F`` of the state features ``s``.
        num_actions (int): number of discrete actions; ``e`` is :func:`repeated_one_hot`.

    Examples:
        >>> film = FiLM(num_features=6, num_actions=3)
        >>> film(torch.randn(4, 6), torch.tensor([0, 1, 2, 1])).shape
        torch.Size([4, 6])
    """

    def __init__(self, num_features: int, num_actions: int) -> None:
        super().__init__()
        self.num_features = int(num_features)
        self.num_actions = int(num_actions)
        encoding = action_encoding_size(num_features, num_actions)
        self.scale = nn.Linear(encoding, num_features)
        self.shift = nn.Linear(encoding, num_features)

    def encode(self, action: torch.Tensor) -> torch.Tensor:
        return repeated_one_hot(action, self.num_actions, self.num_features)

    def modulation(self, action: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(γ(e), β(e))`` for action indices of any shape."""
        encoded = self.encode(action).to(self.scale.weight.dtype)
        return self.scale(encoded), self.shift(encoded)

    def forward(self, features: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        gamma, beta = self.modulation(action)
        return gamma * features + beta

    def all_actions(self, features: torch.Tensor) -> torch.Tensor:
        """FiLM output for every candidate action: ``[*batch, F]`` → ``[*batch, n, F]``."""
        gamma, beta = self.modulation(torch.arange(self.num_actions, device=features.device))
        return gamma * features.unsqueeze(-2) + beta
