"""Several policies' values in closed form: least-squares temporal differences (LSTD-Q) on random features.

:func:`~torchrl_fusion.calibration.fitted_policy_values` trains a small network per policy and fit by thousands of
gradient steps: a minute for the calibration's thirteen policies on a 2-core CPU. The Bellman equation of a fixed
policy is linear in a linear value function, so on fixed features ``ψ(s, a) = e_a ⊗ φ(s)`` its fixed point is one
linear solve per policy, every backup taken at once. The task network's own features cannot carry it (learned for
``Q*``, they cannot represent a policy that loops: :func:`~torchrl_fusion.calibration.least_squares_policy_value`);
random ReLU features of the standardised observation, drawn afresh for each fit, are generic — as random-feature
regression approximates a kernel machine. The features' spread between fits plays the part of the networks'
initialisations.
"""

from __future__ import annotations

import math

import torch
from tensordict import TensorDictBase, unravel_key

from torchrl_fusion.calibration.horizon_value import _flat_observations
from torchrl_fusion.calibration.transitions import _check_policies, _several_rewards

__all__ = ["linear_policy_values", "lstd_weights", "random_relu_features"]


def random_relu_features(
    observations: torch.Tensor, num_features: int, *, reference: torch.Tensor | None = None, generator=None
) -> torch.Tensor:
    """``[relu(z W + b), z, 1]`` with ``z`` the observations standardised (by ``reference``'s mean and spread),
    ``W ~ N(0, 1)`` and ``b ~ U(−2, 2)``: ``num_features`` random ReLU features, the linear terms and a constant.

    Args:
        observations (torch.Tensor): ``[..., d]`` flattened observations (several calls with the same ``generator``
            state draw the same features: pass a generator seeded alike).
        num_features (int): the random features.

    Keyword Args:
        reference (torch.Tensor, optional): ``[N, d]`` observations to standardise by. Defaults to ``observations``.
        generator (torch.Generator, optional): draws ``W`` and ``b``.

    Examples:
        >>> random_relu_features(torch.randn(10, 3), 8, generator=torch.Generator().manual_seed(0)).shape
        torch.Size([10, 12])
    """
    if isinstance(num_features, bool) or int(num_features) != num_features or num_features < 1:
        raise ValueError(f"num_features must be an integer >= 1, got {num_features!r}.")
    reference = observations.reshape(-1, observations.shape[-1]) if reference is None else reference
    mean, spread = reference.mean(0), reference.std(0).nan_to_num(0.0).clamp_min(1e-6)
    z = (observations - mean) / spread
    weight = torch.randn(z.shape[-1], int(num_features), generator=generator, dtype=z.dtype)
    bias = (torch.rand(int(num_features), generator=generator, dtype=z.dtype) * 4 - 2).to(z.dtype)
    return torch.cat([torch.relu(z @ weight + bias), z, torch.ones_like(z[..., :1])], -1)


def lstd_weights(
    x: torch.Tensor,
    x_next: torch.Tensor,
    actions: torch.Tensor,
    following: torch.Tensor,
    rewards: torch.Tensor,
    *,
    gamma: float,
    continues: torch.Tensor,
    ridge: float,
) -> torch.Tensor:
    """The LSTD-Q weights ``θ`` of ``Q^π(s, a) = φ(s)ᵀ θ_a`` for ``P`` policies and ``R`` rewards on flat transitions.

    Solves ``(Σ_t ψ_t ψ_tᵀ − γ Σ_t c_t ψ_t Σ_a' π_t(a') ψ'_{t,a'}ᵀ + λ I) θ = Σ_t ψ_t r_t`` with ``ψ = e_a ⊗ φ``,
    ``c_t`` whether the transition continues and ``λ`` ``ridge`` times the mean feature energy. The first term is
    shared by the policies; the second is summed only over the next actions a policy takes (one for a greedy policy),
    and each policy's is the closest other policy's corrected where the two differ (exact, in another order of sums).

    Args:
        x, x_next (torch.Tensor): ``φ(s_t)``, ``φ(s_{t+1})`` ``[N, d]``.
        actions (torch.Tensor): the stored action indices ``[N]``.
        following (torch.Tensor): ``π_p(· | s_{t+1})`` ``[P, N, n]``.
        rewards (torch.Tensor): ``[R, N]``.

    Keyword Args:
        gamma (float): the discount.
        continues (torch.Tensor): ``[N]``, 1 where the value of ``s_{t+1}`` is bootstrapped.
        ridge (float): the relative ridge.

    Returns:
        ``θ`` ``[P, R, n, d]``.
    """
    if not (math.isfinite(ridge) and ridge > 0):
        raise ValueError(f"ridge must be a positive number, got {ridge}.")
    num_policies, _, n = following.shape
    d = x.shape[-1]
    x, x_next = x.double(), x_next.double()
    shared = torch.zeros(n, d, n, d, dtype=torch.float64)
    vector = torch.zeros(rewards.shape[0], n, d, dtype=torch.float64)
    by_action = [actions == a for a in range(n)]
    for a, rows in enumerate(by_action):
        shared[a, :, a] = x[rows].T @ x[rows]
        vector[:, a] = rewards[:, rows].double() @ x[rows]
    lam = ridge * float(x.square().sum(-1).mean()) * torch.eye(n * d, dtype=torch.float64)
    discounts = gamma * continues.double().view(1, -1, 1) * following.double()  # [P, N, n]
    # The policies mostly agree on the next action (a fused policy leaves most of the task's greedy actions alone):
    # the bootstrap term is built once for each step's commonest next action, and each policy's from the closest one
    # built before it (a spanning tree over where they differ), correcting only the steps where the two differ —
    # on the grid and Pong fronts a tenth of the products of one term per policy.
    commonest = torch.nn.functional.one_hot(discounts.argmax(-1).mode(0).values, n).double()
    nodes = torch.cat([(gamma * continues.double().unsqueeze(-1) * commonest).unsqueeze(0), discounts])
    _subtract_bootstrap(shared, x, x_next, by_action, nodes[0])
    matrices, weights = {0: shared}, [None] * num_policies
    parents = _closest_first(nodes)
    children = {node: sum(parent == node for parent in parents.values()) for node in [0, *parents]}
    for node, parent in parents.items():
        matrix = matrices[parent].clone()
        _subtract_bootstrap(matrix, x, x_next, by_action, nodes[node] - nodes[parent])
        children[parent] -= 1
        if children[parent] == 0:
            del matrices[parent]
        if children[node]:
            matrices[node] = matrix
        solved = torch.linalg.solve(matrix.reshape(n * d, n * d) + lam, vector.reshape(-1, n * d).T)  # [n·d, R]
        weights[node - 1] = solved.T.reshape(-1, n, d)
    return torch.stack(weights)


def _closest_first(nodes: torch.Tensor) -> dict[int, int]:
    """``{node: parent}`` of a minimum spanning tree rooted at node 0 (Prim's), in the order the nodes join it; the
    distance of two nodes ``[N, n]`` is the number of rows where they differ."""
    distance = torch.stack([(nodes != node).any(-1).sum(-1) for node in nodes])
    best, parent_of = distance[0].clone(), torch.zeros(len(nodes), dtype=torch.long)
    joined, parents = torch.zeros(len(nodes), dtype=torch.bool), {}
    joined[0] = True
    for _ in range(len(nodes) - 1):
        node = int(best.masked_fill(joined, torch.iinfo(best.dtype).max).argmin())
        parents[node], joined[node] = int(parent_of[node]), True
        closer = distance[node] < best
        best, parent_of = torch.where(closer, distance[node], best), torch.where(closer, node, parent_of)
    return parents


def _subtract_bootstrap(matrix, x, x_next, by_action, discount) -> None:
    """``matrix[a, :, a'] −= Σ_{t: a_t = a} discount[t, a'] φ(s_t) φ(s_{t+1})ᵀ``, over the steps where it is not 0."""
    for a, rows in enumerate(by_action):
        for a_next in range(discount.shape[-1]):
            taken = rows & (discount[:, a_next] != 0)
            if bool(taken.any()):
                matrix[a, :, a_next] -= x[taken].T @ (discount[taken, a_next].unsqueeze(-1) * x_next[taken])


@torch.no_grad()
def linear_policy_values(
    episodes: TensorDictBase,
    policies: torch.Tensor,
    actions: torch.Tensor,
    valid: torch.Tensor,
    *,
    observation_keys=("observation",),
    gamma: float,
    reward: torch.Tensor | None = None,
    bootstrap_truncated: bool = False,
    num_features: int = 256,
    ridge: float = 1e-3,
    fits: int = 3,
    seed: int = 0,
) -> torch.Tensor:
    """``P`` policies' discounted values at every stored episode's first state, by LSTD-Q on random ReLU features
    (:func:`lstd_weights`, :func:`random_relu_features`): no gradient step.

    Args:
        episodes, policies, actions, valid: as :func:`~torchrl_fusion.calibration.fitted_policy_values`.

    Keyword Args:
        observation_keys (sequence of NestedKey): the observations the features are drawn from (each flattened per
            step and concatenated).
        gamma (float): the discount, in ``(0, 1)``.
        reward (torch.Tensor, optional): ``[K, T]`` per-step rewards to value instead of the stored task reward, or
            ``[R, K, T]`` for several (one solve serves them all). Defaults to the stored task reward.
        bootstrap_truncated: as :func:`~torchrl_fusion.calibration.fitted_policy_value`.
        num_features (int, optional): random features per fit. Defaults to 256.
        ridge (float, optional): the ridge relative to the mean feature energy. Defaults to ``1e-3`` (as
            :func:`~torchrl_fusion.calibration.least_squares_policy_value`'s).
        fits (int, optional): independent draws of the features: their spread is the estimate's own. Defaults to 3.
        seed (int, optional): seeds the draws; the caller's RNG is untouched.

    Returns:
        ``[P, fits, K]`` (``[R, P, fits, K]`` for ``R`` rewards).

    Examples:
        >>> from tensordict import TensorDict
        >>> episodes = TensorDict({"observation": torch.randn(2, 3, 1), "next": {"observation": torch.randn(2, 3, 1),
        ...     "reward": torch.ones(2, 3, 1), "terminated": torch.zeros(2, 3, 1, dtype=torch.bool)}}, [2, 3])
        >>> values = linear_policy_values(episodes, torch.full((4, 2, 3, 2), 0.5), torch.zeros(2, 3, dtype=torch.long),
        ...     torch.ones(2, 3, dtype=torch.bool), gamma=0.9, num_features=8)
        >>> values.shape
        torch.Size([4, 3, 2])
    """
    _check_policies(policies, episodes)
    if not 0.0 < gamma < 1.0:
        raise ValueError(f"linear_policy_values values discounted returns: gamma must lie in (0, 1), got {gamma}.")
    if isinstance(fits, bool) or int(fits) != fits or fits < 1:
        raise ValueError(f"fits must be an integer >= 1, got {fits!r}.")
    rewards, ends, several = _several_rewards(episodes, policies[0], valid, reward, bootstrap_truncated)
    continues = ~ends[valid]
    stacked = torch.stack([r[valid] for r in rewards])  # [R, N]
    keys = list(observation_keys)
    flat, _ = _flat_observations(episodes, keys)
    current = torch.cat([flat.get(key) for key in keys], -1)  # [K, T, d]
    following_obs = torch.cat([flat.get(unravel_key(("next", key))) for key in keys], -1)
    following = torch.zeros_like(policies)
    following[:, :, :-1] = policies[:, :, 1:]
    stored_actions = actions[valid].long()
    start = policies[:, :, 0].double()  # [P, K, n]
    values = []
    for fit in range(int(fits)):
        generator = torch.Generator().manual_seed(int(seed) * 1000 + fit)
        state = generator.get_state()
        x = random_relu_features(current[valid], num_features, generator=generator)
        generator.set_state(state)  # the same W and b for the next observations and the first states
        x_next = random_relu_features(following_obs[valid], num_features, reference=current[valid], generator=generator)
        generator.set_state(state)
        x_start = random_relu_features(current[:, 0], num_features, reference=current[valid], generator=generator)
        theta = lstd_weights(
            x, x_next, stored_actions, following[:, valid], stacked, gamma=gamma, continues=continues, ridge=ridge
        )  # [P, R, n, d]
        q_start = torch.einsum("kd,prad->prka", x_start.double(), theta)  # [P, R, K, n]
        weights = start.unsqueeze(1)
        values.append(torch.where(weights > 0, weights * q_start, 0.0).sum(-1))  # [P, R, K]
    values = torch.stack(values, 2).to(torch.get_default_dtype())  # [P, R, fits, K]
    return values.movedim(1, 0) if several else values[:, 0]
