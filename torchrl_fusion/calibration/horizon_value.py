"""Several policies' returns within an evaluation horizon, fitted jointly from stored transitions.

:func:`~torchrl_fusion.calibration.fitted_policy_value` evaluates one policy with a copy of the task's Q-network and
the task's discount. What an evaluation measures is neither: it counts the undiscounted return of episodes cut at a
step limit ``H``, and it is asked of several candidate settings at once. :func:`fitted_policy_values` estimates that
quantity directly — ``Q_h(s, a) = r + Σ_a' π(a'|s') Q_{h−1}(s', a')`` with ``Q_0 = 0``, the number of steps left ``h``
an input of the value network — for ``P`` policies in one fit: one small network per policy, all applied in one batched matmul per layer
(:class:`IndependentMLPs`). A transition stored at any step
is a valid sample for every ``h`` (the dynamics do not depend on the clock), so each sample draws its own ``h``
(:class:`RandomStepsToGo`, a replay-buffer transform).
"""

from __future__ import annotations

import math

import torch
from tensordict import TensorDictBase, unravel_key
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs.transforms import Compose, Transform

from torchrl_fusion.calibration.member_replay import ExpandMembers
from torchrl_fusion.calibration.policy_value import _fit_policy_value
from torchrl_fusion.calibration.transitions import _check_policies, _several_rewards, _transitions
from torchrl_fusion.objectives.fitted_q import FittedQEvaluationLoss

__all__ = ["IndependentMLPs", "RandomStepsToGo", "fitted_policy_values", "policy_value_ensemble"]

STEPS_TO_GO = "steps_to_go"
"""The key of the value network's clock input: the steps left ``h / H`` (1 at an episode's first step)."""


class RandomStepsToGo(Transform):
    """Draws the steps left ``h ∈ {1, …, H}`` for every sampled transition (a replay-buffer transform).

    Writes ``h / H`` at ``"steps_to_go"`` and ``(h − 1) / H`` at ``("next", "steps_to_go")``, and marks the
    transition terminal where ``h = 1`` (no step is left to bootstrap from), so that fitted Q evaluation learns the
    return within ``h`` steps.

    Args:
        horizon (int): ``H``, the evaluation's step limit.

    Examples:
        >>> from tensordict import TensorDict
        >>> sample = TensorDict({"next": {"terminated": torch.zeros(4, 1, dtype=torch.bool)}}, [4])
        >>> sample = RandomStepsToGo(1)(sample)
        >>> sample["steps_to_go"].squeeze(-1), sample["next", "terminated"].all()
        (tensor([1., 1., 1., 1.]), tensor(True))
    """

    def __init__(self, horizon: int) -> None:
        if int(horizon) != horizon or horizon < 1:
            raise ValueError(f"the horizon must be an integer >= 1 (the evaluation's step limit), got {horizon!r}.")
        super().__init__(in_keys=[], out_keys=[STEPS_TO_GO, ("next", STEPS_TO_GO)])
        self.horizon = int(horizon)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        shape = tensordict.shape
        left = torch.randint(1, self.horizon + 1, (*shape, 1))
        tensordict.set(STEPS_TO_GO, left / self.horizon)
        tensordict.set(("next", STEPS_TO_GO), (left - 1) / self.horizon)
        terminated = tensordict.get(("next", "terminated")).reshape(*shape, 1).bool()
        tensordict.set(("next", "terminated"), terminated | (left == 1))
        return tensordict


class IndependentMLPs(nn.Module):
    """``P`` MLPs with their own weights, applied to ``[*B, P, d]`` inputs in one batched matmul per layer.

    The same networks as torchrl's :class:`~torchrl.modules.MultiAgentMLP` with ``share_params=False`` and
    ``centralized=False`` (ReLU between layers, each layer initialised as :class:`torch.nn.Linear`), without its
    ``vmap``: on this project's 2-core CPU a fitted-Q update of 7 members at batch 256 took 2.1 ms here against 4.4 ms
    there, and the joint fit runs thousands of them.

    Args:
        in_features (int): ``d`` (the inputs, concatenated on the last dim, in all).
        out_features (int): the outputs of each member.
        num_members (int): ``P``.

    Keyword Args:
        num_cells (int, optional): the hidden layers' width. Defaults to 64.
        depth (int, optional): the number of hidden layers. Defaults to 2.

    Examples:
        >>> nets = IndependentMLPs(4, 3, num_members=5)
        >>> nets(torch.randn(8, 5, 4)).shape
        torch.Size([8, 5, 3])
        >>> x = torch.randn(8, 5, 4)
        >>> torch.allclose(nets(x)[:, 1], nets.member(1)(x[:, 1]), atol=1e-6)
        True
    """

    def __init__(self, in_features: int, out_features: int, num_members: int, *, num_cells: int = 64, depth: int = 2):
        super().__init__()
        sizes = [int(in_features), *[int(num_cells)] * int(depth), int(out_features)]
        if min(sizes) < 1 or num_members < 1:
            raise ValueError(f"IndependentMLPs needs positive sizes, got layers {sizes} and {num_members} members.")
        self.num_members = int(num_members)
        self.weights = nn.ParameterList(nn.Parameter(torch.empty(num_members, a, b)) for a, b in zip(sizes, sizes[1:]))
        self.biases = nn.ParameterList(nn.Parameter(torch.empty(num_members, 1, b)) for b in sizes[1:])
        self.reset_parameters()

    def reset_parameters(self) -> None:
        with torch.no_grad():
            for weight, bias in zip(self.weights, self.biases):
                bound = weight.shape[1] ** -0.5  # nn.Linear's default: U(±1/√fan_in) for both
                weight.uniform_(-bound, bound)
                bias.uniform_(-bound, bound)

    def forward(self, *inputs: torch.Tensor) -> torch.Tensor:
        x = torch.cat(inputs, -1) if len(inputs) > 1 else inputs[0]
        if x.ndim < 2 or x.shape[-2] != self.num_members or x.shape[-1] != self.weights[0].shape[1]:
            raise ValueError(
                f"IndependentMLPs expects [*B, {self.num_members}, {self.weights[0].shape[1]}] inputs, got {tuple(x.shape)}."
            )
        batch = x.shape[:-2]
        hidden = x.reshape(-1, *x.shape[-2:]).transpose(0, 1)  # [P, N, d]
        last = len(self.weights) - 1
        for layer, (weight, bias) in enumerate(zip(self.weights, self.biases)):
            hidden = torch.baddbmm(bias, hidden, weight)
            if layer < last:
                hidden = torch.relu(hidden)
        return hidden.transpose(0, 1).reshape(*batch, self.num_members, -1)

    def member(self, index: int) -> nn.Sequential:
        """Member ``index`` as a plain :class:`torch.nn.Sequential` of ``Linear`` and ``ReLU`` (a copy)."""
        layers = []
        for layer, (weight, bias) in enumerate(zip(self.weights, self.biases)):
            linear = nn.Linear(weight.shape[1], weight.shape[2])
            with torch.no_grad():
                linear.weight.copy_(weight[index].T)
                linear.bias.copy_(bias[index, 0])
            layers += [linear, nn.ReLU()] if layer < len(self.weights) - 1 else [linear]
        return nn.Sequential(*layers)


def policy_value_ensemble(
    observation_keys,
    observation_size: int,
    num_actions: int,
    num_members: int,
    *,
    horizon: int | None = None,
    num_cells: int = 64,
    depth: int = 2,
    heads: tuple[int, ...] = (),
) -> TensorDictModule:
    """``M`` independent action-value MLPs in one module: reads ``[*B, M]`` batches, writes ``"action_value"``
    ``[*B, M, *heads, n]`` (member ``m`` on slice ``m``; with ``heads``, several value functions per member on its
    shared hidden layers, as :class:`~torchrl_fusion.objectives.FittedQEvaluationLoss` learns them).

    Args:
        observation_keys (list of NestedKey): the observations read, each ``[*B, M, d_i]`` (concatenated,
            ``observation_size`` in all).
        observation_size (int): their total size per step.
        num_actions (int): ``n``.
        num_members (int): ``M``.

    Keyword Args:
        horizon (int, optional): read the clock input ``"steps_to_go"`` too (:class:`RandomStepsToGo`).
        num_cells, depth: each member's hidden layers. Defaults to 2 layers of 64.
        heads (tuple of int, optional): the value functions of each member (e.g. ``(P, R)``: ``P`` policies and ``R``
            rewards). Defaults to ``()``: one.

    Examples:
        >>> from tensordict import TensorDict
        >>> net = policy_value_ensemble(["observation"], 4, 3, 5, horizon=20)
        >>> data = TensorDict({"observation": torch.randn(8, 5, 4), "steps_to_go": torch.ones(8, 5, 1)}, [8, 5])
        >>> net(data)["action_value"].shape
        torch.Size([8, 5, 3])
        >>> policy_value_ensemble(["observation"], 4, 3, 5, horizon=20, heads=(7, 2))(data)["action_value"].shape
        torch.Size([8, 5, 7, 2, 3])
    """
    keys = [*observation_keys, *([STEPS_TO_GO] if horizon is not None else [])]
    heads = tuple(int(h) for h in heads)
    network = IndependentMLPs(
        int(observation_size) + (1 if horizon is not None else 0),
        int(num_actions) * math.prod(heads),
        int(num_members),
        num_cells=num_cells,
        depth=depth,
    )
    if heads:
        network = _Heads(network, heads)
    return TensorDictModule(network, in_keys=keys, out_keys=["action_value"])


class _Heads(nn.Module):
    """``[*B, M, prod(heads)·n]`` outputs of :class:`IndependentMLPs` as ``[*B, M, *heads, n]``."""

    def __init__(self, network: IndependentMLPs, heads: tuple[int, ...]) -> None:
        super().__init__()
        self.network = network
        self.heads = heads

    def forward(self, *inputs: torch.Tensor) -> torch.Tensor:
        return self.network(*inputs).unflatten(-1, (*self.heads, -1))


def _flat_observations(episodes: TensorDictBase, observation_keys: list) -> tuple[TensorDictBase, int]:
    """The entries the fit reads, each observation flattened to ``[K, T, d]`` floats, and their total size ``d``."""
    keys = [
        *observation_keys,
        *[unravel_key(("next", key)) for key in observation_keys],
        ("next", "reward"),
        ("next", "terminated"),
    ]
    missing = [key for key in keys if episodes.get(key, None) is None]
    if missing:
        raise KeyError(
            f"the stored episodes have no {missing} (their keys: {sorted(map(str, episodes.keys(True, True)))})."
        )
    flat = episodes.select(*keys)
    size = 0
    for key in observation_keys:
        for entry in (key, unravel_key(("next", key))):
            flat.set(entry, flat.get(entry).reshape(*episodes.shape, -1).to(torch.get_default_dtype()))
        size += flat.get(key).shape[-1]
    return flat, size


def fitted_policy_values(
    episodes: TensorDictBase,
    policies: torch.Tensor,
    actions: torch.Tensor,
    valid: torch.Tensor,
    *,
    observation_keys=("observation",),
    horizon: int | None = None,
    gamma: float = 1.0,
    reward: torch.Tensor | None = None,
    bootstrap_truncated: bool = False,
    updates: int = 3000,
    batch_size: int = 256,
    lr: float = 1e-3,
    target_update_interval: int = 25,
    num_cells: int = 64,
    depth: int = 2,
    fits: int = 1,
    share_policies: bool = False,
    seed: int = 0,
) -> torch.Tensor:
    """Fitted Q evaluation of ``P`` policies at once; returns each one's value at every stored episode's first state.

    With ``horizon`` ``H``: the expected return within ``H`` steps (discounted by ``gamma``, undiscounted by default)
    — what an evaluation of episodes cut at ``H`` steps measures, so that a ratio of two is a predicted retention in
    the evaluation's own units. Without it: the discounted value ``V^π`` (``gamma < 1`` then).

    Args:
        episodes (TensorDictBase): ``[K, T]`` padded stored episodes with the observation keys at the step and
            under ``"next"``, ``("next", "reward")`` and ``("next", "terminated")``.
        policies (torch.Tensor): ``π_p(a | s_t)`` ``[P, K, T, n]`` at every stored step (e.g. each candidate
            setting's greedy fused action, and the task's greedy one as the reference).
        actions (torch.Tensor): the stored action indices ``[K, T]``.
        valid (torch.Tensor): ``[K, T]``, the stored (unpadded) steps.

    Keyword Args:
        observation_keys (sequence of NestedKey): the observations the value networks read (each flattened per step
            and concatenated; for large images a convolutional value network, as
            :func:`~torchrl_fusion.calibration.fitted_policy_value` trains from the task's, suits better).
        horizon (int, optional): ``H`` (the evaluation's step limit). Defaults to none: discounted values.
        gamma (float, optional): the discount. Defaults to 1 (needs ``horizon``).
        reward (torch.Tensor, optional): ``[K, T]`` per-step rewards to evaluate instead of the stored task reward, or
            ``[R, K, T]``: ``R`` rewards valued in the same fit, each network then with a head per reward, each reward
            scaled to unit standard deviation over the stored steps while it is fitted so that no reward's errors
            dominate the shared layers (values are linear in the reward: the scale is undone). Defaults to the stored
            task reward.
        bootstrap_truncated: as :func:`~torchrl_fusion.calibration.fitted_policy_value`.
        updates, batch_size, lr, target_update_interval: as :func:`~torchrl_fusion.calibration.fitted_policy_value`;
            ``updates / target_update_interval`` backups (120 by default) must exceed ``H`` for a reward ``H`` steps
            away to reach the first state.
        num_cells, depth: each policy's value network (:func:`policy_value_ensemble`), trained from scratch.
        fits (int, optional): independent fits per policy (other initialisations, the same batches), trained side
            by side: their spread is the fit's own error. Defaults to 1.
        share_policies (bool, optional): one network per fit with a head per policy, instead of one network per
            policy and fit: about a third of the time for the calibration's 13 policies, but the policies' values
            then share their errors — on Highway every candidate's predicted retention came out 2–5 points lower
            (``results/prediction/shared_heads.md``), so the calibration keeps independent networks. Defaults to
            ``False``.
        seed (int, optional): seeds the initialisation and the sampling; the caller's RNG is left as it was.

    Returns:
        ``[P, fits, K]``: the value of each policy at each stored episode's first state, per fit (``[R, P, fits, K]``
        for ``R`` rewards).

    Examples:
        >>> from tensordict import TensorDict
        >>> episodes = TensorDict({"observation": torch.zeros(2, 3, 1), "next": {"observation": torch.zeros(2, 3, 1),
        ...     "reward": torch.ones(2, 3, 1), "terminated": torch.zeros(2, 3, 1, dtype=torch.bool)}}, [2, 3])
        >>> policies = torch.full((4, 2, 3, 2), 0.5)
        >>> values = fitted_policy_values(episodes, policies, torch.zeros(2, 3, dtype=torch.long),
        ...     torch.ones(2, 3, dtype=torch.bool), horizon=3, updates=10)
        >>> values.shape
        torch.Size([4, 1, 2])
    """
    _check_policies(policies, episodes)
    if horizon is None and not gamma < 1.0:
        raise ValueError("without a horizon the values are discounted: gamma must be < 1 (or give the horizon).")
    if not 0.0 < gamma <= 1.0:
        raise ValueError(f"gamma must lie in (0, 1], got {gamma}.")
    if int(fits) != fits or fits < 1:
        raise ValueError(f"fits must be an integer >= 1, got {fits!r}.")
    num_policies, n = policies.shape[0], policies.shape[-1]
    fits = int(fits)
    observation_keys = list(observation_keys)
    episodes, observation_size = _flat_observations(episodes, observation_keys)
    rewards, terminated, several = _several_rewards(episodes, policies[0], valid, reward, bootstrap_truncated)
    reward, scale = rewards[0], torch.ones(1)
    if several:
        reward = torch.stack(rewards, -1).to(torch.get_default_dtype())  # [K, T, R]
        scale = reward[valid].std(0)
        scale = torch.where(torch.isfinite(scale) & (scale > 0), scale, torch.ones_like(scale))
        reward = reward / scale
    # Members and heads: one network per fit with a head per policy (share_policies), or one per policy and fit
    # (member p·fits + f); either way a head per reward when there are several.
    members = fits if share_policies else num_policies * fits
    per_member = policies if share_policies else policies.repeat_interleave(fits, 0)  # [P or P·fits, K, T, n]
    per_step = per_member.movedim(0, 2)  # [K, T, P (or P·fits), n]
    data = _transitions(episodes, observation_keys, per_step, actions, valid, reward, terminated)
    target_policy = data.get(("next", "target_policy"))  # [N, P (or P·fits), n]
    if several:  # [N, 1 (policies), R]: each reward broadcast over the policies
        data.set(("next", "reward"), data.get(("next", "reward")).reshape(data.shape[0], 1, len(rewards)))
    data = data.exclude(("next", "target_policy"))  # stored once; ExpandMembers gives each sample its members
    if share_policies:
        target_policy = target_policy.unsqueeze(1).expand(-1, members, -1, -1)  # [N, fits, P, n]
        if several:
            target_policy = target_policy.unsqueeze(-2)  # [N, fits, P, 1, n]: the same policy for every reward
    elif several:
        target_policy = target_policy.unsqueeze(-2)  # [N, P·fits, 1, n]
    data.set(("next", "target_policy"), target_policy.contiguous())
    expand = ExpandMembers(members, per_member=[("next", "target_policy")])
    replay = TensorDictReplayBuffer(
        storage=LazyTensorStorage(data.shape[0]),  # _fit_policy_value sizes each draw
        transform=Compose(expand, RandomStepsToGo(horizon)) if horizon is not None else expand,
    )
    replay.extend(data)
    heads = (*((num_policies,) if share_policies else ()), *((len(rewards),) if several else ()))
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        network = policy_value_ensemble(
            observation_keys,
            observation_size,
            n,
            members,
            horizon=horizon,
            num_cells=num_cells,
            depth=depth,
            heads=heads,
        )
    loss = FittedQEvaluationLoss(network, gamma=gamma)
    _fit_policy_value(
        loss,
        replay,
        batch_size=min(batch_size, data.shape[0]),
        updates=updates,
        lr=lr,
        target_update_interval=target_update_interval,
        seed=seed,
    )
    with torch.no_grad():
        first = episodes[:, 0].select(*observation_keys).unsqueeze(1).expand(episodes.shape[0], members).contiguous()
        if horizon is not None:
            first.set(STEPS_TO_GO, torch.ones(*first.shape, 1))
        values = network(first).get("action_value")  # [K, members, *heads, n]
    start = policies[:, :, 0].movedim(0, 1).to(values.dtype)  # [K, P, n]
    if share_policies:
        values = values.movedim(1, 2)  # [K, P, fits, (R,) n]
    else:
        values = values.unflatten(1, (num_policies, fits))  # [K, P, fits, (R,) n]
    start = start.unsqueeze(2)  # [K, P, 1, n]
    if several:
        start = start.unsqueeze(-2)
    values = torch.where(start > 0, start * values, 0.0).sum(-1)  # [K, P, fits, (R)]
    if not several:
        return values.permute(1, 2, 0)  # [P, fits, K]
    return (values * scale).permute(3, 1, 2, 0)  # [R, P, fits, K], in each reward's own units
