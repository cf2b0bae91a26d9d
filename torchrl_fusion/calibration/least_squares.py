"""A closed-form alternative to fitted Q evaluation: least-squares policy evaluation on the task Q-network's last-layer
features."""

from __future__ import annotations

import math

import torch
from tensordict import TensorDictBase, unravel_key
from tensordict.nn import TensorDictModuleBase

from torchrl_fusion.calibration.transitions import _reward_and_ends

__all__ = ["least_squares_policy_value", "output_layer_features", "stored_features"]


def _output_layer(network: torch.nn.Module) -> torch.nn.Linear:
    layers = [m for m in network.modules() if isinstance(m, torch.nn.Linear)]
    if not layers:
        raise TypeError(
            f"least-squares evaluation reads the features entering the value network's last nn.Linear layer; "
            f"{type(network).__name__} has none (use method='fitted')."
        )
    return layers[-1]


@torch.no_grad()
def output_layer_features(network: TensorDictModuleBase, data: TensorDictBase) -> torch.Tensor:
    """The inputs of ``network``'s last :class:`torch.nn.Linear` layer on ``data`` (``[*B, d]``): the features its
    action values are a linear function of.

    Examples:
        >>> from tensordict import TensorDict
        >>> from tensordict.nn import TensorDictModule
        >>> net = TensorDictModule(torch.nn.Sequential(torch.nn.Linear(3, 4), torch.nn.ReLU(), torch.nn.Linear(4, 2)),
        ...                        ["observation"], ["action_value"])
        >>> output_layer_features(net, TensorDict({"observation": torch.randn(5, 3)}, [5])).shape
        torch.Size([5, 4])
    """
    captured = []
    handle = _output_layer(network).register_forward_pre_hook(lambda _, inputs: captured.append(inputs[0]))
    try:
        network(data.select(*network.in_keys).clone(False))
    finally:
        handle.remove()
    return captured[-1].reshape(*data.batch_size, -1)


@torch.no_grad()
def least_squares_policy_value(
    episodes: TensorDictBase,
    value_network: TensorDictModuleBase,
    policy: torch.Tensor,
    actions: torch.Tensor,
    valid: torch.Tensor,
    *,
    gamma: float,
    reward: torch.Tensor | None = None,
    bootstrap_truncated: bool = False,
    ridge: float = 1e-3,
    features: tuple[torch.Tensor, torch.Tensor] | None = None,
) -> torch.Tensor:
    """``V^π`` at each stored episode's first state by least-squares temporal differences (LSTD-Q) on the value
    network's own features — the fixed point of the Bellman equation of ``π`` in closed form, no gradient step.

    ``Q^π(s, a) = φ(s)ᵀ w_a + b_a`` with ``φ`` the features entering the network's last linear layer (for the task's
    Q-network: what the DQN learned to represent its action values with). The weights solve
    ``Σ_t ψ_t (ψ_t − γ (1 − terminated_t) Σ_a' π(a'|s_{t+1}) ψ'_{t, a'})ᵀ θ = Σ_t ψ_t r_t`` over the stored transitions
    (``ψ = e_a ⊗ [φ(s), 1]``), with a ridge of ``ridge`` times the mean feature energy on the diagonal. Every Bellman
    backup is taken at once, so a policy that loops (and never collects the reward) is valued as such wherever the
    stored transitions cover the loop. Arguments as :func:`fitted_policy_value`.

    Keyword Args:
        ridge (float, optional): the relative ridge. Defaults to ``1e-3`` (chosen on ``results/grid_sensitivity``).
        features (tuple, optional): ``(φ(s_t), φ(s_{t+1}))`` ``[K, T, d]`` from an earlier call
            (:func:`output_layer_features`), to evaluate several policies without recomputing them.

    Returns:
        ``V^π(s_0)`` ``[K]`` per stored episode.
    """
    if not (math.isfinite(ridge) and ridge > 0):
        raise ValueError(f"ridge must be a positive number, got {ridge}.")
    reward, terminated = _reward_and_ends(episodes, policy, valid, reward, bootstrap_truncated)
    if features is None:
        features = stored_features(episodes, value_network)
    phi, phi_next = (torch.cat([f, torch.ones_like(f[..., :1])], -1).double() for f in features)
    n = policy.shape[-1]
    continues = (~terminated).double()
    following = torch.zeros_like(policy, dtype=torch.float64)
    following[:, :-1] = policy[:, 1:].double()
    x, x_next = phi[valid], phi_next[valid]  # [N, d + 1]
    a, r = actions[valid].long(), reward[valid].double()
    weight = (gamma * continues[valid]).unsqueeze(-1) * following[valid]  # [N, n]: γ (1 − term) π(a'|s')
    d = x.shape[-1]
    matrix = torch.zeros(n, d, n, d, dtype=torch.float64)
    vector = torch.zeros(n, d, dtype=torch.float64)
    for action in range(n):
        rows = a == action
        xa = x[rows]
        matrix[action, :, action] += xa.T @ xa
        # − γ Σ_a' π(a'|s') φ(s')ᵀ for every next action a' at once: [d, n·d]
        discounted = (weight[rows].unsqueeze(-1) * x_next[rows].unsqueeze(1)).reshape(len(xa), n * d)
        matrix[action] -= (xa.T @ discounted).reshape(d, n, d)
        vector[action] = xa.T @ r[rows]
    matrix = matrix.reshape(n * d, n * d)
    scale = float(x.square().sum(-1).mean())
    matrix += ridge * scale * torch.eye(n * d, dtype=torch.float64)
    theta = torch.linalg.solve(matrix, vector.reshape(-1)).reshape(n, d)
    start_values = phi[:, 0] @ theta.T  # [K, n]
    start = policy[:, 0].double()
    return torch.where(start > 0, start * start_values, 0.0).sum(-1).to(torch.get_default_dtype())


def stored_features(episodes: TensorDictBase, value_network: TensorDictModuleBase) -> tuple[torch.Tensor, torch.Tensor]:
    """:func:`output_layer_features` at every stored step and at its next observation: ``(φ(s_t), φ(s_{t+1}))``."""
    keys = list(value_network.in_keys)
    current = output_layer_features(value_network, episodes.select(*keys))
    following = episodes.select(*[unravel_key(("next", key)) for key in keys]).get("next")
    return current, output_layer_features(value_network, following)
