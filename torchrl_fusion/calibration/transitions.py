"""Stored episodes as the transitions a policy evaluation trains on: rewards, ends, next-step policies."""

from __future__ import annotations

import math

import torch
from tensordict import TensorDict, TensorDictBase, unravel_key

__all__ = ["greedy_probabilities"]


def greedy_probabilities(log_prob_or_values: torch.Tensor, legal: torch.Tensor) -> torch.Tensor:
    """The one-hot of the legal argmax (the greedy policy of a log-probability or action-value tensor ``[..., n]``).

    Examples:
        >>> greedy_probabilities(torch.tensor([[0.2, 0.9, 0.5]]), torch.tensor([[True, False, True]]))
        tensor([[0., 0., 1.]])
    """
    best = log_prob_or_values.masked_fill(~legal, -math.inf).argmax(-1, keepdim=True)
    return torch.zeros_like(log_prob_or_values, dtype=torch.get_default_dtype()).scatter_(-1, best, 1.0)


def _transitions(
    episodes: TensorDictBase,
    observation_keys: list,
    policy: torch.Tensor,
    actions: torch.Tensor,
    valid: torch.Tensor,
    reward: torch.Tensor,
    terminated: torch.Tensor,
) -> TensorDictBase:
    """The valid stored steps as flat transitions, each with ``π(·|s')`` (the policy at the episode's next step)."""
    following = torch.zeros_like(policy)
    following[:, :-1] = policy[:, 1:]
    data = TensorDict(
        {
            "action": actions.long(),
            "next": {
                "reward": reward.to(torch.get_default_dtype()).unsqueeze(-1),
                "terminated": terminated.unsqueeze(-1),
                "target_policy": following.to(torch.get_default_dtype()),
            },
        },
        batch_size=episodes.batch_size,
    )
    for key in observation_keys:
        data.set(key, episodes.get(key))
        data.set(unravel_key(("next", key)), episodes.get(unravel_key(("next", key))))
    return data[valid]


def _reward_and_ends(
    episodes: TensorDictBase,
    policy: torch.Tensor,
    valid: torch.Tensor,
    reward: torch.Tensor | None,
    bootstrap_truncated: bool,
) -> tuple[torch.Tensor, torch.Tensor]:
    """The checked per-step reward ``[K, T]`` (the stored task reward by default) and where no bootstrap follows:
    a terminal step, and (without ``bootstrap_truncated``) each episode's last stored step."""
    if policy.shape[:2] != episodes.shape or policy.ndim != 3:
        raise ValueError(f"policy must be [K, T, n] with [K, T] = {tuple(episodes.shape)}, got {tuple(policy.shape)}.")
    if not bool(valid.any()):
        raise ValueError("no valid stored step to evaluate the policy on.")
    if reward is None:
        reward = episodes.get(("next", "reward")).reshape(episodes.shape)
    elif reward.shape != episodes.shape:
        raise ValueError(f"reward must be [K, T] = {tuple(episodes.shape)}, got {tuple(reward.shape)}.")
    ended = episodes.get(("next", "terminated")).reshape(episodes.shape).bool()
    last = valid & ~torch.cat([valid[:, 1:], torch.zeros_like(valid[:, :1])], 1)  # each episode's last stored step
    return reward, ended | (last & (not bootstrap_truncated))


def _check_policies(policies: torch.Tensor, episodes: TensorDictBase) -> None:
    """``policies`` must be ``[P, K, T, n]`` over the ``[K, T]`` stored episodes."""
    if policies.ndim != 4 or policies.shape[1:3] != episodes.shape:
        raise ValueError(
            f"policies must be [P, K, T, n] with [K, T] = {tuple(episodes.shape)}, got {tuple(policies.shape)}."
        )


def _several_rewards(
    episodes: TensorDictBase,
    policy: torch.Tensor,
    valid: torch.Tensor,
    reward: torch.Tensor | None,
    bootstrap_truncated: bool,
) -> tuple[list[torch.Tensor], torch.Tensor, bool]:
    """:func:`_reward_and_ends` for a ``[K, T]`` reward, or each of a ``[R, K, T]`` stack: ``(rewards, ends, several)``,
    ``rewards`` a list of ``[K, T]`` and ``several`` whether a stack was given."""
    several = reward is not None and reward.ndim == 3
    rewards = list(reward) if several else [reward]
    if not rewards:
        raise ValueError("reward is [R, K, T] with R = 0: give at least one reward.")
    checked = [_reward_and_ends(episodes, policy, valid, r, bootstrap_truncated) for r in rewards]
    return [r for r, _ in checked], checked[0][1], several
