"""A per-episode budget of task advantage: the fused policy may give up only so much of the task's value."""

from __future__ import annotations

import math

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from torchrl_fusion._checks import check_finite_float, check_finite_tensor
from torchrl_fusion.modules.keys import FusionKeys, set_derived

__all__ = ["TaskAdvantageBudget"]


class TaskAdvantageBudget(TensorDictModuleBase):
    """Allows, at each step, only the actions whose task advantage the episode's remaining budget covers.

    The performance-difference lemma states what a policy ``π`` gives up of the task policy's value from the start
    state: ``V^φ(s_0) − V^π(s_0) = E_π[Σ_t γ^t (V^φ(s_t) − Q^φ(s_t, a_t))]``, the task advantage it forgoes along
    its own steps. This module turns it into a constraint of each rollout. With the greedy task policy's action
    values ``Q`` (a DQN's), the cost of an action is ``c_t(a) = max_{a' legal} Q(s_t, a') − Q(s_t, a) ≥ 0``; an episode
    starts with the budget

    ``B = (1 − retention) · max(V(s_0) − floor, 0)``,   ``V(s_0) = max_a Q(s_0, a)``,

    and an action is allowed while its cost is at most what is left, ``c_t(a) ≤ B − Σ_{t' < t} c_{t'}(a_{t'})``. The
    task's greedy action costs nothing and is always allowed, so the fusion always has a choice; the fused policy is
    renormalised over the allowed actions by the fusion operator's mask. Each step's cost is counted in full (no
    ``γ^t``), so the forgone discounted value is at most ``B`` to the extent that ``Q`` is the task policy's.

    ``floor`` is the value of an episode that fails the task, in the units of ``Q`` (0 for a task whose failure
    earns nothing; ``−(1 − γ^H) / (1 − γ)`` for a −1-per-step task that times out after ``H`` steps):
    the budget is a share of what the task policy gains over failing, as the retention measure is.

    Reads ``keys.action_value``, ``keys.task_budget`` (what is left of this episode's budget, ``[*batch, 1]``;
    NaN or absent at an episode's first step) and the optional ``keys.action_mask``; writes
    ``keys.budget_action_mask`` (the legal actions the budget allows, the mask the fused policy is built on) and
    ``keys.task_budget_after`` (the budget left after each candidate action, ``[*batch, num_actions]``), of which
    :class:`~torchrl_fusion.transforms.TaskBudgetTracker` keeps the taken action's for the next step.

    Args:
        retention (float): the share of ``V(s_0) − floor`` the fused policy keeps, in ``[0, 1]``; 1 allows only
            actions the task values as much as its greedy one.

    Keyword Args:
        floor (float, optional): the value of a failed episode, in the units of ``Q``. Defaults to 0.
        keys (FusionKeys, optional): the tensordict keys, shared with the fused actor and the transform.

    Examples:
        >>> from tensordict import TensorDict
        >>> budget = TaskAdvantageBudget(0.9)
        >>> td = TensorDict({"action_value": torch.tensor([[10.0, 9.5, 8.0]])}, batch_size=[1])
        >>> budget(td)["budget_action_mask"]  # B = 0.1 · 10 = 1: the third action costs 2
        tensor([[ True,  True, False]])
        >>> td["task_budget_after"]
        tensor([[ 1.0000,  0.5000, -1.0000]])
    """

    def __init__(self, retention: float, *, floor: float = 0.0, keys: FusionKeys | None = None) -> None:
        super().__init__()
        retention = check_finite_float(retention, "retention")
        if not 0.0 <= retention <= 1.0:
            raise ValueError(f"retention must lie in [0, 1] (the share of the task's value kept), got {retention}.")
        self.retention = retention
        self.floor = check_finite_float(floor, "floor")
        self.keys = keys = keys if keys is not None else FusionKeys()
        self.in_keys = [keys.action_value, keys.task_budget] + ([keys.action_mask] if keys.action_mask else [])
        self.out_keys = [keys.budget_action_mask, keys.task_budget_after]

    def initial_budget(self, start_value: torch.Tensor) -> torch.Tensor:
        """``B = (1 − retention) · max(V(s_0) − floor, 0)`` for the start values ``V(s_0)``."""
        return (start_value - self.floor).clamp_min(0.0) * (1.0 - self.retention)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        keys = self.keys
        q = tensordict.get(keys.action_value)
        mask = tensordict.get(keys.action_mask, None) if keys.action_mask is not None else None
        legal_q = q if mask is None else q.masked_fill(~mask, -math.inf)
        value = legal_q.amax(-1, keepdim=True)
        if not math.isfinite(value.sum().item()):  # NaN/inf values, or a mask row without a legal action
            check_finite_tensor(q, f"task action values {keys.action_value!r}")
            raise ValueError(f"the action mask {keys.action_mask!r} has a row without a legal action.")
        cost = value - legal_q  # >= 0; +inf where illegal
        left = tensordict.get(keys.task_budget, None)
        if left is None:
            left = self.initial_budget(value)
        else:
            left = left.to(value.dtype).reshape(value.shape)
            left = torch.where(torch.isnan(left), self.initial_budget(value), left)  # an episode's first step
        set_derived(tensordict, keys.budget_action_mask, cost <= left)
        set_derived(tensordict, keys.task_budget_after, left - cost)
        return tensordict

    def extra_repr(self) -> str:
        return f"retention={self.retention}, floor={self.floor}"
