"""Each evaluated method as a fused actor: ``dqn``, ``rudder``, ``morl``, ``static``, ``dynamic`` and the other
operators, built from the task and intent modules with the resolved fusion settings."""

from __future__ import annotations

from torchrl_fusion.modules import FUSION_OPERATORS, FusedActor, FusionOperator, TaskAdvantageBudget
from torchrl_fusion.pipeline.config import METHODS, ConfigError
from torchrl_fusion.pipeline.factories import build
from torchrl_fusion.pipeline.fusion_settings import FusionSettings

__all__ = ["build_actor", "fusion_operator", "reads_no_intent_model"]


def fusion_operator(operator) -> str | FusionOperator:
    """``fusion.operator`` as :class:`~torchrl_fusion.modules.FusedActor` takes it: a registered name, or the
    operator a ``_target_`` node builds."""
    if isinstance(operator, dict):  # a user's operator: {_target_: mypkg.MyOperator, **kwargs}
        return build(operator, "fusion.operator", kinds=(FusionOperator,))
    if operator not in FUSION_OPERATORS:
        raise ConfigError(
            f"fusion.operator = {operator!r} is not a registered operator ({sorted(FUSION_OPERATORS)}); "
            f"give a registered name or a node with a _target_."
        )
    return operator


def build_actor(
    settings: FusionSettings, method: str, task_actor, intent, morl_actor=None, *, action_space: str = "categorical"
) -> FusedActor:
    """The fused actor configured as ``method`` (one of :data:`~torchrl_fusion.pipeline.config.METHODS`) with the
    resolved ``settings`` (:func:`~torchrl_fusion.pipeline.calibration.resolve_fusion_settings`): DQN and MORL act on their Q-network alone, RUDDER on the
    intent policy at ``T_min``, static fusion and the other operators at a fixed ``T_ψ``, dynamic fusion with the
    schedule (its transform, :class:`~torchrl_fusion.pipeline.fusion_settings.FusionTransforms`). With
    ``settings.budget`` the fusing methods (not the DQN, MORL or RUDDER baselines) choose within the task-advantage
    budget (:class:`~torchrl_fusion.modules.TaskAdvantageBudget`)."""
    common = dict(
        task_temperature=settings.t_task,
        intent_temperature=settings.intent_temperature(method),
        action_space=action_space,
    )
    task_values = task_actor.module[0]
    if method == "dqn":
        return FusedActor(task_values, intent, fusion="task", **common)
    if method == "morl":
        if morl_actor is None:
            raise ValueError("method 'morl' needs the MORL checkpoint (run train_morl first).")
        return FusedActor(morl_actor.module[0], intent, fusion="task", **common)
    if method == "rudder":
        return FusedActor(task_values, intent, fusion="intent", **common)
    if settings.budget is not None:
        common["budget"] = TaskAdvantageBudget(settings.budget, floor=settings.budget_floor)
    if method in ("static", "dynamic"):
        return FusedActor(task_values, intent, fusion=fusion_operator(settings.operator), **common)
    if method in ("product", "mixture", "entropy_threshold", "entropy_weighted"):
        return FusedActor(task_values, intent, fusion=method, **common)
    raise ValueError(f"unknown method {method!r}; choose from {METHODS}.")


def reads_no_intent_model(methods) -> bool:
    """Whether an evaluation of ``methods`` can run without an intent model: DQN and MORL act on one Q-network alone
    (a user checks the task policy before any intent model exists), so no fusion setting is read either."""
    return set(methods) <= {"dqn", "morl"}
