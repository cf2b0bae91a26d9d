"""Tensordict keys shared by the fused actor and the :class:`~torchrl_fusion.transforms.DynamicTemperature` transform."""

from __future__ import annotations

from dataclasses import dataclass

from tensordict import TensorDict, TensorDictBase
from tensordict.utils import NestedKey

__all__ = ["FusionKeys", "set_derived"]


def set_derived(tensordict: TensorDictBase, key: NestedKey, value) -> TensorDictBase:
    """``tensordict.set(key, value)`` without tensordict's per-write validation, for a per-step entry computed from
    the tensordict's own entries (its leading dims are the batch shape, its device theirs, by construction).

    At batch 1 the validation costs more than the op that made the value; TorchRL's env step writes its outputs
    the same way. A nested key, another tensordict type, or a value on another device than the tensordict's (which
    ``set`` would move) takes the public, validated ``set``.
    """
    if isinstance(key, str) and type(tensordict) is TensorDict:
        device = tensordict.device
        if device is None or value.device == device:
            return tensordict._set_str(key, value, inplace=False, validated=True)
    return tensordict.set(key, value)


@dataclass(frozen=True)
class FusionKeys:
    """The tensordict entries read and written by dynamic policy fusion.

    Pass the same instance to :class:`~torchrl_fusion.modules.FusedActor` and
    :class:`~torchrl_fusion.transforms.DynamicTemperature` when renaming an entry.

    Attributes:
        action_value: task action values ``Q(s_t, ·)``, ``[*batch, num_actions]`` (read).
        intent_action_value: intent action values ``Q'(s_t, ·)`` for every candidate action (read).
        action_mask: boolean legal-action mask, ``[*batch, num_actions]`` (read; ``None``: no mask).
        action: the chosen action, in the action spec's encoding (written by the actor).
        task_log_prob: ``log π_φ(·|s_t)`` (written).
        intent_log_prob: ``log π_ψ(·|s_t)`` (written).
        fused_log_prob: ``log π_f(·|s_t)`` (written).
        redistributed_reward: the candidate redistributed rewards of Eq. 1,
            ``r_t(a) = Q'_t(a) − Q'_{t−1}(a_{t−1})`` for every ``a`` (written by the actor, read by the transform).
        intent_temperature: ``T_ψ`` for the current step, ``[*batch, 1]`` (carried by the transform, read by the actor).
        accumulated_intent_reward: ``g``, the episode's accumulated shifted reward, ``[*batch, 1]`` (carried).
        last_intent_value: ``Q'_{t−1}(a_{t−1})``, 0 at an episode start, ``[*batch, 1]`` (carried).
        candidate_index: continuous actions: which of the candidate actions was taken, ``[*batch]`` (written by
            :class:`~torchrl_fusion.modules.SampledPolicyFusion`). When the tensordict holds it,
            ``redistributed_reward`` has one entry per candidate and the transform reads the taken one at this index
            instead of from the action.
        task_budget: what is left of the episode's task-advantage budget, ``[*batch, 1]``, NaN at an episode's
            first step (carried by :class:`~torchrl_fusion.transforms.TaskBudgetTracker`, read by
            :class:`~torchrl_fusion.modules.TaskAdvantageBudget`).
        budget_action_mask: the legal actions the budget allows, ``[*batch, num_actions]`` (written by the budget,
            read by the fused policy as its mask).
        task_budget_after: the budget left after each candidate action (written by the budget, read by the
            transform).
    """

    action_value: NestedKey = "action_value"
    intent_action_value: NestedKey = "intent_action_value"
    action_mask: NestedKey | None = "action_mask"
    action: NestedKey = "action"
    task_log_prob: NestedKey = "task_log_prob"
    intent_log_prob: NestedKey = "intent_log_prob"
    fused_log_prob: NestedKey = "fused_log_prob"
    redistributed_reward: NestedKey = "redistributed_reward"
    intent_temperature: NestedKey = "intent_temperature"
    accumulated_intent_reward: NestedKey = "accumulated_intent_reward"
    last_intent_value: NestedKey = "last_intent_value"
    candidate_index: NestedKey = "candidate_index"
    task_budget: NestedKey = "task_budget"
    budget_action_mask: NestedKey = "budget_action_mask"
    task_budget_after: NestedKey = "task_budget_after"
