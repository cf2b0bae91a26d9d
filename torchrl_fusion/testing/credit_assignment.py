"""Synthetic episodes with a known credit assignment, for testing and benchmarking return decomposition."""

from __future__ import annotations

import torch
from tensordict import TensorDict

__all__ = ["marker_episodes"]


def marker_episodes(
    num_episodes: int,
    *,
    num_features: int = 8,
    num_actions: int = 4,
    min_length: int = 20,
    max_length: int = 50,
    marker_probability: float = 0.3,
    binary: bool = False,
    generator: torch.Generator | None = None,
) -> TensorDict:
    """Random padded episodes whose score counts the steps where a marker feature is on.

    Feature 0 is the marker (0/1, on with ``marker_probability``), the others are Gaussian noise;
    actions are uniform. The score is the number of marked steps, or with ``binary=True`` 1 if at
    least 25 % of the episode's steps are marked and 0 otherwise. An ideal return decomposition
    redistributes reward exactly to the marked steps.

    Returns:
        a ``[num_episodes, max_length]`` TensorDict with ``"observation"``, ``"action"``, ``"mask"``
        (valid steps), ``"marker"`` and ``"score"`` (the episode's score repeated at every step).
    """
    n, horizon = num_episodes, max_length
    lengths = torch.randint(min_length, max_length + 1, (n,), generator=generator)
    mask = torch.arange(horizon).expand(n, horizon) < lengths.unsqueeze(-1)
    observation = torch.randn(n, horizon, num_features, generator=generator)
    marker = (torch.rand(n, horizon, generator=generator) < marker_probability) & mask
    observation[..., 0] = marker.to(observation.dtype)
    count = marker.sum(-1).to(torch.float32)
    score = (count >= 0.25 * lengths).to(torch.float32) if binary else count
    return TensorDict(
        observation=observation,
        action=torch.randint(num_actions, (n, horizon), generator=generator),
        mask=mask,
        marker=marker,
        score=score.unsqueeze(-1).expand(n, horizon).clone(),
        batch_size=[n, horizon],
    )
