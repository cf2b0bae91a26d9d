"""Each evaluated method as a fused actor: ``dqn``, ``rudder``, ``morl``, ``static``, ``dynamic`` and the other
operators, built from the task and intent modules with the resolved fusion settings."""

from __future__ import annotations

from torchrl_fusion.modules import FUSION_OPERATORS, FusedActor, FusionOperator
from torchrl_fusion.pipeline.calibration import resolve_fusion
from torchrl_fusion.pipeline.config import FUSION_SETTINGS, METHODS, ConfigError
from torchrl_fusion.pipeline.factories import build, registration

__all__ = ["build_actor", "reads_no_intent_model", "static_temperature"]


def _fusion_operator(config: dict) -> str | FusionOperator:
    operator = config["fusion"]["operator"]
    if isinstance(operator, dict):  # a user's operator: {_target_: mypkg.MyOperator, **kwargs}
        return build(operator, "fusion.operator", kinds=(FusionOperator,))
    if operator not in FUSION_OPERATORS:
        raise ConfigError(
            f"fusion.operator = {operator!r} is not a registered operator ({sorted(FUSION_OPERATORS)}); "
            f"give a registered name or a node with a _target_."
        )
    return operator


def static_temperature(config: dict) -> float:
    """Static fusion's ``T_ψ``: ``fusion.static_temperature``, or ``T_max / 2`` (the paper's) when it is null."""
    fusion = config["fusion"]
    if fusion["static_temperature"] is not None:
        return fusion["static_temperature"]
    if fusion["t_max"] is None:
        raise ValueError(
            "fusion.t_max is null: resolve the fusion settings first (pipeline.calibration.resolve_fusion)."
        )
    return fusion["t_max"] / 2


def build_actor(config: dict, method: str, task_actor, intent, morl_actor=None) -> FusedActor:
    """The fused actor configured as ``method`` (one of :data:`METHODS`); null fusion settings are resolved first
    (calibrated or the paper's, see :func:`~torchrl_fusion.pipeline.calibration.resolve_fusion`)."""
    if any(config["fusion"][name] is None for name in FUSION_SETTINGS):
        config, _ = resolve_fusion(config)
    fusion = config["fusion"]
    static = static_temperature(config)
    common = dict(task_temperature=fusion["t_task"], action_space=registration(config).action_space)
    task_values = task_actor.module[0]
    if method == "dqn":
        return FusedActor(task_values, intent, fusion="task", intent_temperature=static, **common)
    if method == "morl":
        if morl_actor is None:
            raise ValueError("method 'morl' needs the MORL checkpoint (run train_morl first).")
        return FusedActor(morl_actor.module[0], intent, fusion="task", intent_temperature=static, **common)
    if method == "rudder":
        return FusedActor(task_values, intent, fusion="intent", intent_temperature=fusion["t_min"], **common)
    if method == "static":
        return FusedActor(task_values, intent, fusion=_fusion_operator(config), intent_temperature=static, **common)
    if method == "dynamic":
        return FusedActor(task_values, intent, fusion=_fusion_operator(config), **common)
    if method in ("product", "mixture", "entropy_threshold", "entropy_weighted"):
        return FusedActor(task_values, intent, fusion=method, intent_temperature=static, **common)
    raise ValueError(f"unknown method {method!r}; choose from {METHODS}.")


def reads_no_intent_model(methods) -> bool:
    """Whether an evaluation of ``methods`` can run without an intent model: DQN and MORL act on one Q-network alone
    (a user checks the task policy before any intent model exists), so no fusion setting is read either."""
    return set(methods) <= {"dqn", "morl"}
