"""The fusion settings a run acts with, resolved once, and the env transforms a fused actor needs.

A config leaves the five settings (``fusion.t_task``, ``t_min``, ``t_max``, ``eta``, ``slope``) null to have them
calibrated from the stored episodes (:func:`~torchrl_fusion.pipeline.calibration.resolve_fusion_settings`). What the actors and
the env transforms read is the result, a :class:`FusionSettings`: numbers only, each with its source, so that nothing
after the resolution reads the raw config or checks for a null again.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from tensordict.utils import NestedKey
from torchrl.data import Unbounded
from torchrl.envs import Compose, InitTracker, TensorDictPrimer

from torchrl_fusion.modules import ConstantTemperatureSchedule
from torchrl_fusion.pipeline.config import FUSION_SETTINGS, ConfigError
from torchrl_fusion.transforms import DynamicTemperature, IntentWindow, TaskBudgetTracker

__all__ = ["FusionSettings", "FusionTransforms", "intent_window"]


def intent_window(config: dict) -> int | None:
    """The steps between restarts of the intent model at run time (``fusion.intent_window``): ``"snippet"`` resolves
    to ``intent.snippet_length`` (``None`` when the model was trained on whole episodes)."""
    window = config["fusion"].get("intent_window", "snippet")
    return config["intent"].get("snippet_length") if window == "snippet" else window


def _resolved_budget(budget) -> float | None:
    """``fusion.budget`` of a resolved config: ``auto`` is left there only where no calibration chose a budget."""
    return None if budget in (None, "auto") else float(budget)


@dataclass(frozen=True)
class FusionSettings:
    """The fusion settings of one run, resolved: the temperatures, the schedule, the operator and the intent window.

    Args:
        t_task (float): ``T_φ``, the task policy's temperature.
        t_min (float): the lower end of ``T_ψ``'s schedule (and RUDDER-as-policy's temperature).
        t_max (float): its upper end.
        eta (float): the schedule's offset ``η``.
        slope (float): the schedule's slope ``m``.
        static_temperature (float): static fusion's fixed ``T_ψ`` (``fusion.static_temperature``, else ``T_max / 2``,
            the paper's).
        operator (str or dict): a registered fusion operator's name, or a ``_target_`` node.
        intent_window (int, optional): the steps between restarts of the intent model (:func:`intent_window`).
        budget (float, optional): the share of the task's value the fused methods keep by a per-episode budget of
            task advantage (:class:`~torchrl_fusion.modules.TaskAdvantageBudget`); none: no budget.
        budget_floor (float, optional): a failed episode's value in the units of the task's ``Q``. Defaults to 0.
        sources (mapping, optional): per setting, ``"explicit"``, ``"calibrated"`` or ``"paper"``.

    Examples:
        >>> from torchrl_fusion.pipeline import load_config
        >>> config = load_config("quickstart", ["fusion.t_task=0.05", "fusion.t_min=0.05", "fusion.t_max=0.5",
        ...                                     "fusion.eta=0", "fusion.slope=10"])
        >>> settings = FusionSettings.from_config(config)
        >>> settings.t_max, settings.static_temperature, settings.intent_temperature("rudder")
        (0.5, 0.25, 0.05)
    """

    t_task: float
    t_min: float
    t_max: float
    eta: float
    slope: float
    static_temperature: float
    operator: Any = "geometric"
    intent_window: int | None = None
    budget: float | None = None
    budget_floor: float = 0.0
    sources: Mapping[str, str] = field(default_factory=dict, compare=False)

    @classmethod
    def from_config(cls, config: dict, sources: Mapping[str, str] | None = None) -> FusionSettings:
        """The settings of a config whose fusion settings are numbers (as
        :func:`~torchrl_fusion.pipeline.calibration.resolve_fusion` returns it).

        Raises:
            ConfigError: a setting is still null (resolve the config first).
        """
        fusion = config["fusion"]
        unresolved = [name for name in FUSION_SETTINGS if fusion[name] is None]
        if unresolved:
            raise ConfigError(
                f"fusion.{unresolved[0]} is null: resolve the fusion settings first "
                f"(torchrl_fusion.pipeline.calibration.resolve_fusion)."
            )
        static = fusion["static_temperature"]
        return cls(
            **{name: float(fusion[name]) for name in FUSION_SETTINGS},
            static_temperature=float(static if static is not None else fusion["t_max"] / 2),
            operator=fusion["operator"],
            intent_window=intent_window(config),
            budget=_resolved_budget(fusion.get("budget")),
            budget_floor=float(fusion.get("budget_floor") or 0.0),
            sources=dict(sources or {}),
        )

    def intent_temperature(self, method: str) -> float | None:
        """The fixed ``T_ψ`` the actor of ``method`` uses: none for ``dynamic`` (the schedule sets it), ``T_min`` for
        ``rudder`` (the intent policy alone), static fusion's for every other method."""
        if method == "dynamic":
            return None
        return self.t_min if method == "rudder" else self.static_temperature


@dataclass(frozen=True)
class FusionTransforms:
    """The transforms an env needs under a fused actor (``InitTracker``, ``DynamicTemperature``, the intent state's
    primer, with a budget :class:`~torchrl_fusion.transforms.TaskBudgetTracker` and, with an intent window, :class:`~torchrl_fusion.transforms.IntentWindow`); picklable, so that each
    collector worker builds its own (:meth:`build`).

    Args:
        settings (FusionSettings): the run's settings.
        hidden_size (int): the intent model's carried state size.
        state_key (NestedKey): where the intent model carries its state.
        intent_temperature (float, optional): the actor's fixed ``T_ψ`` (static fusion and the baselines): ``g`` is
            still tracked, the schedule is not used. Defaults to none: the dynamic schedule.

    Examples:
        >>> settings = FusionSettings(0.05, 0.05, 0.5, 0.0, 10.0, static_temperature=0.25)
        >>> FusionTransforms(settings, hidden_size=64, state_key="intent_state").build()[1].schedule.t_max
        0.5
    """

    settings: FusionSettings
    hidden_size: int
    state_key: NestedKey
    intent_temperature: float | None = None

    @classmethod
    def for_actor(cls, settings: FusionSettings, intent, method: str = "dynamic") -> FusionTransforms:
        """The transforms for ``intent``'s state under the actor of ``method``."""
        return cls(settings, intent.hidden_size, intent.keys.state, settings.intent_temperature(method))

    def build(self) -> Compose:
        """A new transform stack (each env, each collector worker, gets its own: the transforms carry state)."""
        s = self.settings
        if self.intent_temperature is None:
            temperature = DynamicTemperature(s.t_min, s.t_max, slope=s.slope, eta=s.eta)
        else:
            temperature = DynamicTemperature(schedule=ConstantTemperatureSchedule(self.intent_temperature))
        transforms = [
            InitTracker(),
            temperature,
            TensorDictPrimer({self.state_key: Unbounded(shape=(self.hidden_size,))}, expand_specs=True),
        ]
        if s.budget is not None:
            transforms.append(TaskBudgetTracker())
        if s.intent_window is not None:  # after DynamicTemperature: it resets the last intent value that one writes
            transforms.append(IntentWindow(s.intent_window, state_key=self.state_key))
        return Compose(*transforms)
