"""What a fusion setting will cost the task and gain the wish, predicted from stored episodes (no environment step).

The first-order estimate of the performance-difference lemma: along the stored states, how much task advantage the
greedy fused action gives up, ``max_a Q(s_t, a) − Q(s_t, a_f)``, and how much intent advantage it gains over the task
policy's action, ``Q'(s_t, a_f) − Q'(s_t, argmax_a Q)``, with ``g`` and ``T_ψ`` replayed along the stored actions
exactly as :class:`~torchrl_fusion.transforms.DynamicTemperature` tracks them. It sees the states the stored episodes
visited, not those the fused policy would visit: a setting that traps the agent in a loop (the grid's static-fusion
failure) is a visitation effect it cannot see.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from torchrl_fusion.modules.fusion import FusionOperator, make_fusion_operator
from torchrl_fusion.modules.policies import boltzmann_log_prob
from torchrl_fusion.modules.temperature import SigmoidTemperatureSchedule

__all__ = ["FusionPrediction", "predict_greedy_fusion", "replay_fused_log_prob", "shifted_intent_reward"]


@dataclass(frozen=True)
class FusionPrediction:
    """Means over the valid stored steps (see :func:`predict_greedy_fusion`).

    Attributes:
        task_cost: ``max_a Q − Q(a_f)``, in the units of ``Q`` (≥ 0; 0: the fused action is the task's).
        intent_gain: ``Q'(a_f) − Q'(argmax Q)``, in the units of ``Q'``.
        overturned: the share of steps where the fused action is not the task policy's greedy one.
        steps: the number of valid stored steps averaged over.
    """

    task_cost: float
    intent_gain: float
    overturned: float
    steps: int


def shifted_intent_reward(
    q_intent: torch.Tensor, legal: torch.Tensor, valid: torch.Tensor, actions: torch.Tensor
) -> torch.Tensor:
    """``r'_t(a_t) = Q'_t(a_t) − mean_{a legal} Q'_t(a)`` along stored actions, ``[K, T]`` (0 on padded steps): the
    increments ``g`` adds up (:class:`~torchrl_fusion.transforms.DynamicTemperature`).

    Examples:
        >>> shifted_intent_reward(torch.tensor([[[1.0, 3.0]]]), torch.ones(1, 1, 2, dtype=torch.bool),
        ...                       torch.ones(1, 1, dtype=torch.bool), torch.tensor([[1]]))
        tensor([[1.]])
    """
    taken = q_intent.gather(-1, actions.long().unsqueeze(-1)).squeeze(-1)
    baseline = (q_intent * legal).sum(-1) / legal.sum(-1).clamp_min(1)
    return torch.where(valid, taken - baseline, 0.0)


def replay_fused_log_prob(
    q_task: torch.Tensor,
    q_intent: torch.Tensor,
    legal: torch.Tensor,
    valid: torch.Tensor,
    actions: torch.Tensor,
    *,
    t_task: float,
    t_min: float,
    t_max: float,
    eta: float = 0.0,
    slope: float = 1.0,
    fusion: str | FusionOperator = "geometric",
) -> tuple[torch.Tensor, torch.Tensor]:
    """The dynamically fused policy's log-probabilities at every stored step, ``g`` replayed along the stored actions.

    ``g`` starts at 0 in each episode and adds ``r'_t(a_t) = Q'_t(a_t) − mean_{a legal} Q'_t(a)`` after each stored
    step; the step's ``T_ψ`` is the schedule's value at the ``g`` before it, as
    :class:`~torchrl_fusion.transforms.DynamicTemperature` tracks it at run time. Shapes as in
    :func:`predict_greedy_fusion`; ``legal`` must allow at least one action at every step, padded ones included.

    Returns:
        ``(log_prob, shifted_reward)``: the fused ``log π_f`` ``[K, T, n]`` (``-inf`` on illegal actions) and
        ``r'_t(a_t)`` ``[K, T]`` (0 on padded steps), the increments ``g`` adds up.
    """
    shifted = shifted_intent_reward(q_intent, legal, valid, actions)
    g_before = shifted.cumsum(-1) - shifted  # g at the start of each step
    schedule = SigmoidTemperatureSchedule(t_min, t_max, slope=slope, eta=eta)
    intent_temperature = schedule(g_before)
    operator = make_fusion_operator(fusion)
    log_prob = operator(
        boltzmann_log_prob(q_task, t_task, legal),
        boltzmann_log_prob(q_intent, intent_temperature.unsqueeze(-1), legal),
        legal,
    )
    return log_prob, shifted


def predict_greedy_fusion(
    q_task: torch.Tensor,
    q_intent: torch.Tensor,
    legal: torch.Tensor,
    valid: torch.Tensor,
    actions: torch.Tensor,
    *,
    t_task: float,
    t_min: float,
    t_max: float,
    eta: float = 0.0,
    slope: float = 1.0,
    fusion: str | FusionOperator = "geometric",
) -> FusionPrediction:
    """The greedy dynamically fused policy's task cost and intent gain along stored episodes.

    ``g`` starts at 0 in each episode and adds ``r'_t(a_t) = Q'_t(a_t) − mean_{a legal} Q'_t(a)`` after each stored
    step; the step's ``T_ψ`` is the schedule's value at the ``g`` before it, as at run time. The fused action is the
    argmax of the operator's fused policy of ``softmax(Q / T_φ)`` and ``softmax(Q' / T_ψ)`` over the legal actions.

    Args:
        q_task (torch.Tensor): ``Q`` for every action, ``[K, T, n]`` (e.g. from
            :func:`~torchrl_fusion.calibration.stored_action_values`).
        q_intent (torch.Tensor): ``Q'`` for every action, ``[K, T, n]``.
        legal (torch.Tensor): boolean ``[K, T, n]``.
        valid (torch.Tensor): boolean ``[K, T]``, the stored (unpadded) steps.
        actions (torch.Tensor): the stored action indices ``[K, T]``.

    Keyword Args:
        t_task, t_min, t_max, eta, slope: the fusion setting (``T_φ`` and the schedule of Eq. 6).
        fusion (str or FusionOperator, optional): the operator. Defaults to ``"geometric"`` (Eq. 5).

    Examples:
        Two stored steps of one episode, two actions: the task prefers action 0 by 1 at both; the intent prefers
        action 1 by 2 at the first and by 0.2 at the second (``Q'`` of the action taken, 1, is 1.0 then 0.1, the legal
        mean 0 both times, so ``g`` is 0 then 1).

        >>> q = torch.tensor([[[1.0, 0.0], [1.0, 0.0]]])
        >>> qi = torch.tensor([[[-1.0, 1.0], [-0.1, 0.1]]])
        >>> legal, valid = torch.ones(1, 2, 2, dtype=torch.bool), torch.ones(1, 2, dtype=torch.bool)
        >>> p = predict_greedy_fusion(q, qi, legal, valid, torch.tensor([[1, 1]]), t_task=1.0, t_min=0.1, t_max=1.0, slope=10.0)
        >>> p.overturned, p.task_cost, round(p.intent_gain, 3)
        (0.5, 0.5, 1.0)
    """
    if q_task.shape != q_intent.shape or q_task.shape != legal.shape or q_task.ndim != 3:
        raise ValueError(
            f"q_task, q_intent and legal must share one [K, T, n] shape, got {tuple(q_task.shape)}, "
            f"{tuple(q_intent.shape)} and {tuple(legal.shape)}."
        )
    if valid.shape != q_task.shape[:2] or actions.shape != q_task.shape[:2]:
        raise ValueError(
            f"valid and actions must be [K, T] = {tuple(q_task.shape[:2])}, got {tuple(valid.shape)} and "
            f"{tuple(actions.shape)}."
        )
    if not bool(valid.any()):
        raise ValueError("no valid stored step to predict on.")
    q_task, q_intent = q_task.double(), q_intent.double()
    legal_safe = legal | ~valid.unsqueeze(-1)  # padded steps: any action, they are left out below
    fused_log_prob, _ = replay_fused_log_prob(
        q_task,
        q_intent,
        legal_safe,
        valid,
        actions,
        t_task=t_task,
        t_min=t_min,
        t_max=t_max,
        eta=eta,
        slope=slope,
        fusion=fusion,
    )
    fused = fused_log_prob.argmax(-1, keepdim=True)
    greedy = q_task.masked_fill(~legal_safe, -torch.inf).argmax(-1, keepdim=True)
    cost = (q_task.gather(-1, greedy) - q_task.gather(-1, fused)).squeeze(-1)
    gain = (q_intent.gather(-1, fused) - q_intent.gather(-1, greedy)).squeeze(-1)
    steps = int(valid.sum())
    return FusionPrediction(
        task_cost=float(cost[valid].mean()),
        intent_gain=float(gain[valid].mean()),
        overturned=float((fused != greedy).squeeze(-1)[valid].double().mean()),
        steps=steps,
    )
