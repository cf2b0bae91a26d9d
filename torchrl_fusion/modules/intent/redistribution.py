"""Reward redistribution (paper Eq. 1): the intent model's predictions turned into per-step rewards."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from tensordict.utils import NestedKey
from torchrl.modules import set_recurrent_mode

__all__ = ["redistribute_rewards", "RewardRedistribution"]


def redistribute_rewards(values: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
    """``r_t = Q̃_t − Q̃_{t−1}`` with ``Q̃_{−1} = 0``; zero on padded steps.

    Over an episode the rewards telescope: ``Σ_t r_t = Q̃_H``, the final prediction.

    Args:
        values (torch.Tensor): predictions ``Q̃``, ``[B, T]`` or ``[B, T, 1]``.
        mask (torch.Tensor, optional): ``[B, T]`` validity (valid steps first).

    Examples:
        >>> redistribute_rewards(torch.tensor([[1.0, 3.0, 2.0]]))
        tensor([[ 1.,  2., -1.]])
    """
    squeeze = values.ndim == 3
    q = values.squeeze(-1) if squeeze else values
    if mask is not None:
        q = torch.where(mask.reshape(q.shape), q, 0.0)
    previous = torch.nn.functional.pad(q[:, :-1], (1, 0))
    rewards = q - previous
    if mask is not None:
        rewards = torch.where(mask.reshape(q.shape), rewards, 0.0)
    return rewards.unsqueeze(-1) if squeeze else rewards


class RewardRedistribution(TensorDictModuleBase):
    """Writes the redistributed reward of stored episodes, from the intent model in sequence mode.

    The reward of step ``t`` is written at ``out_key`` (``("next", "intent_reward")`` by default, shaped
    like torchrl rewards ``[B, T, 1]``) — the human-induced reward that MORL's relabelling uses.

    Args:
        intent_model (IntentLSTM): the trained model.

    Keyword Args:
        out_key (NestedKey, optional): where to write ``r_t``. Defaults to ``("next", "intent_reward")``.
    """

    def __init__(self, intent_model, *, out_key: NestedKey = ("next", "intent_reward")) -> None:
        super().__init__()
        self.intent_model = intent_model
        keys = intent_model.keys
        self.in_keys = [*keys.state_entries, keys.action, keys.mask]
        self.out_keys = [out_key, keys.value]

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        with set_recurrent_mode(True):
            tensordict = self.intent_model(tensordict)
        keys = self.intent_model.keys
        values = tensordict.get(keys.value)
        tensordict.set(self.out_keys[0], redistribute_rewards(values, tensordict.get(keys.mask, None)))
        return tensordict
