"""Reward shaping of sampled transitions: a learner's training reward, never the stored data."""

from __future__ import annotations

from typing import Callable

import torch
from tensordict import TensorDictBase
from torchrl.envs.transforms import Transform

__all__ = ["RewardShaping"]


class RewardShaping(Transform):
    """Adds ``scale · term(transition)`` to the ``("next", reward_key)`` of each sampled transition.

    A replay-buffer transform (``ReplayBuffer(..., transform=RewardShaping(...))``): it changes the batches
    a loss samples, not the storage, so stored trajectories (the data the user scores) and reported scores keep
    the environment's reward. ``term`` sees the whole transition (``observation``, ``("next", ...)``, ``action``),
    so it can express a per-event bonus as well as a potential difference ``γ·Φ(s') − Φ(s)``.

    Args:
        term (callable): a transition TensorDict ``[*B]`` → a tensor of shape ``[*B]`` or the reward's ``[*B, 1]``.

    Keyword Args:
        scale (float, optional): multiplies the term. Defaults to 1.
        reward_key (NestedKey, optional): the reward shaped, under ``"next"``. Defaults to ``"reward"``.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> bonus = RewardShaping(lambda td: td["next", "hit"].float(), scale=0.1)
        >>> td = TensorDict({"next": {"hit": torch.tensor([[True], [False]]), "reward": torch.zeros(2, 1)}}, [2])
        >>> bonus(td)["next", "reward"]
        tensor([[0.1000],
                [0.0000]])
    """

    def __init__(
        self, term: Callable[[TensorDictBase], torch.Tensor], *, scale: float = 1.0, reward_key="reward"
    ) -> None:
        if not callable(term):
            raise TypeError(f"RewardShaping's term must be callable (transition → tensor), got {type(term).__name__}.")
        super().__init__(in_keys=[], out_keys=[("next", reward_key)])
        self.term, self.scale, self.reward_key = term, float(scale), reward_key

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        reward = tensordict.get(("next", self.reward_key))
        term = self.term(tensordict)
        if term.shape == reward.shape[:-1]:
            term = term.unsqueeze(-1)
        if term.shape != reward.shape:
            raise ValueError(
                f"RewardShaping's term returned shape {list(term.shape)} for a batch of shape {list(tensordict.shape)}; "
                f"expected {list(reward.shape[:-1])} or the reward's {list(reward.shape)}."
            )
        tensordict.set(("next", self.reward_key), reward + self.scale * term.to(reward.dtype))
        return tensordict

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        raise RuntimeError(
            "RewardShaping shapes sampled transitions (use it as a replay-buffer transform), not env steps."
        )
