"""A two-state, two-action problem whose policy values are known in closed form: stored episodes that cover every
(state, action), stationary policies on them and a tabular Q-network — for tests of fitted Q evaluation.

From ``s0``: ``a0 → s1`` (reward 0), ``a1 →`` end (reward 1). From ``s1``: ``a0 →`` end (reward 2), ``a1 → s0``
(reward 0). Observations are one-hot.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule

__all__ = ["GAMMA", "S0", "S1", "two_state_episodes", "two_state_policy", "two_state_table", "two_state_value"]

GAMMA = 0.9
S0, S1 = torch.tensor([1.0, 0.0]), torch.tensor([0.0, 1.0])


def two_state_episodes() -> tuple[TensorDict, torch.Tensor, torch.Tensor]:
    """Three stored episodes covering every (state, action), padded to 3 steps: [K=3, T=3]."""
    paths = [  # (state, action, reward, next state, terminated)
        [(S0, 0, 0.0, S1, False), (S1, 0, 2.0, S1, True)],
        [(S0, 1, 1.0, S0, True)],
        [(S0, 0, 0.0, S1, False), (S1, 1, 0.0, S0, False), (S0, 1, 1.0, S0, True)],
    ]
    k, t = len(paths), 3
    obs, nxt = torch.zeros(k, t, 2), torch.zeros(k, t, 2)
    action, reward = torch.zeros(k, t, dtype=torch.long), torch.zeros(k, t, 1)
    terminated, valid = torch.zeros(k, t, 1, dtype=torch.bool), torch.zeros(k, t, dtype=torch.bool)
    for i, path in enumerate(paths):
        for j, (s, a, r, s2, done) in enumerate(path):
            obs[i, j], nxt[i, j], action[i, j], reward[i, j], terminated[i, j], valid[i, j] = s, s2, a, r, done, True
    episodes = TensorDict(
        {
            "observation": obs,
            "action": action,
            "mask": valid,
            "next": {"observation": nxt, "reward": reward, "terminated": terminated},
        },
        [k, t],
    )
    return episodes, action, valid


def two_state_policy(episodes: TensorDict, p_s0_a0: float, p_s1_a0: float) -> torch.Tensor:
    """A stationary policy as probabilities at every stored step."""
    at_s0 = episodes.get("observation")[..., :1]
    s0 = torch.tensor([p_s0_a0, 1 - p_s0_a0])
    s1 = torch.tensor([p_s1_a0, 1 - p_s1_a0])
    return at_s0 * s0 + (1 - at_s0) * s1


def two_state_value(p: float, q: float) -> float:
    """V^π(s0) for π(a0|s0) = p, π(a0|s1) = q: V0 = p γ V1 + (1 − p), V1 = 2 q + (1 − q) γ V0."""
    # V0 = p γ (2q + (1 − q) γ V0) + (1 − p)
    return (2 * p * GAMMA * q + (1 - p)) / (1 - p * GAMMA**2 * (1 - q))


def two_state_table(values: torch.Tensor | None = None) -> TensorDictModule:
    """A tabular Q (a bias-free linear map of the one-hot state): it can represent any Q exactly."""
    linear = torch.nn.Linear(2, 2, bias=False)
    with torch.no_grad():
        linear.weight.copy_(values.T if values is not None else torch.zeros(2, 2))
    return TensorDictModule(linear, ["observation"], ["action_value"])
