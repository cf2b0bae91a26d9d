"""Potential-based reward shaping for training a value network on sampled transitions."""
from __future__ import annotations

from typing import Callable

import torch
from tensordict import TensorDictBase
from torchrl.envs.transforms import Transform

__all__ = ["PotentialShaping"]


class PotentialShaping(Transform):
    """Adds ``F = scale·(γ·Φ(s')·(1 − terminated) − Φ(s))`` to the reward of each transition.

    Shaping of this form leaves the optimal policy of the discounted task unchanged (Ng, Harada & Russell,
    1999: the shaped return differs from the true one by ``−scale·Φ(s_0)`` only), while giving a learner a
    dense signal where the task's own reward is sparse. Terminal states have potential 0, so an
    episode's shaping terms telescope to ``−scale·Φ(s_0)``; a truncated step still bootstraps with ``Φ(s')``.

    Meant as a replay-buffer transform (``ReplayBuffer(..., transform=PotentialShaping(...))``): it
    shapes the batches a loss samples, never the stored data, so stored trajectories and reported
    scores keep the environment's reward.

    Args:
        potential (callable): observation tensor ``[*B, D]`` → potential ``[*B]`` or ``[*B, 1]``.
        gamma (float): the discount of the loss the batches feed; must be in ``(0, 1]``.

    Keyword Args:
        scale (float, optional): multiplies the shaping term. Defaults to 1.
        observation_key (NestedKey, optional): the observation Φ reads. Defaults to ``"observation"``.
        reward_key (NestedKey, optional): the reward shaped, under ``"next"``. Defaults to ``"reward"``.
        terminated_key (NestedKey, optional): the terminal flag, under ``"next"``. Defaults to ``"terminated"``.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> shaping = PotentialShaping(lambda obs: -obs.abs().sum(-1), gamma=1.0)
        >>> td = TensorDict({"observation": torch.tensor([[2.0]]),
        ...                  "next": {"observation": torch.tensor([[1.0]]), "reward": torch.zeros(1, 1),
        ...                           "terminated": torch.zeros(1, 1, dtype=torch.bool)}}, [1])
        >>> shaping(td)["next", "reward"]  # moving closer to 0 is rewarded
        tensor([[1.]])
    """

    def __init__(
        self,
        potential: Callable[[torch.Tensor], torch.Tensor],
        gamma: float,
        *,
        scale: float = 1.0,
        observation_key="observation",
        reward_key="reward",
        terminated_key="terminated",
    ) -> None:
        if not 0.0 < gamma <= 1.0:
            raise ValueError(f"PotentialShaping needs a discount gamma in (0, 1], got {gamma}.")
        if not callable(potential):
            raise TypeError(f"potential must be callable (observation → potential), got {type(potential).__name__}.")
        super().__init__(in_keys=[observation_key], out_keys=[("next", reward_key)])
        self.potential, self.gamma, self.scale = potential, float(gamma), float(scale)
        self.observation_key, self.reward_key, self.terminated_key = observation_key, reward_key, terminated_key

    def _potential(self, observation: torch.Tensor, reward: torch.Tensor) -> torch.Tensor:
        value = self.potential(observation)
        if value.shape != reward.shape:
            if value.shape != reward.shape[:-1]:
                raise ValueError(
                    f"potential returned shape {list(value.shape)} for observations of shape {list(observation.shape)}; "
                    f"expected {list(reward.shape[:-1])} or {list(reward.shape)} (the reward's)."
                )
            value = value.unsqueeze(-1)
        return value

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        reward = tensordict.get(("next", self.reward_key))
        terminated = tensordict.get(("next", self.terminated_key)).reshape(reward.shape)
        here = self._potential(tensordict.get(self.observation_key), reward)
        there = self._potential(tensordict.get(("next", self.observation_key)), reward)
        shaping = self.gamma * there * (~terminated).to(reward.dtype) - here
        tensordict.set(("next", self.reward_key), reward + self.scale * shaping.to(reward.dtype))
        return tensordict

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        raise RuntimeError("PotentialShaping shapes sampled transitions (a replay-buffer transform), not env steps.")
