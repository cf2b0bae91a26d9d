"""The schema of the ``fusion`` section: the five fusion settings, the paper's values, and the calibration's rules."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Optional

from torchrl_fusion.calibration import ADHERENCE_ESTIMATORS, DEFAULT_RULES
from torchrl_fusion.pipeline.config.checks import ConfigError, _finite, _positive

__all__ = [
    "CalibrationRules",
    "FUSION_SETTINGS",
    "FusionConfig",
    "INTENT_VALUES",
    "PAPER_FUSION",
    "RETENTION_ESTIMATORS",
    "SELECTIONS",
]


PAPER_FUSION = {"t_task": 0.4, "t_min": 1.0, "t_max": 10.0, "eta": 0.0, "slope": 1.0}
"""The paper's fusion settings (Table 2's caption; slope 1): what a null setting means with ``fusion.calibrate=false``."""


FUSION_SETTINGS = tuple(PAPER_FUSION)


INTENT_VALUES = ("rudder", "task_continuation", "auto")
"""What ``fusion.intent_values`` may name (:func:`torchrl_fusion.pipeline.intent.load_fusion_intent`)."""


SELECTIONS = ("rules", "predicted")
"""How ``fusion.calibration.select`` chooses a setting (:mod:`torchrl_fusion.pipeline.calibration`)."""


RETENTION_ESTIMATORS = ("joint", "linear", "task_copy")
"""What ``fusion.calibration.retention_estimator`` may name (:func:`torchrl_fusion.calibration.predicted_front`)."""


@dataclass
class CalibrationRules:
    """The constants of :func:`torchrl_fusion.calibration.calibrate_fusion`'s rules (its docstring gives the reasoning)."""

    task_entropy: float = DEFAULT_RULES["task_entropy"]
    intent_decides: float = DEFAULT_RULES["intent_decides"]
    task_decides: float = DEFAULT_RULES["task_decides"]
    slope_factor: float = DEFAULT_RULES["slope_factor"]
    eta_rule: str = DEFAULT_RULES["eta_rule"]  # zero | midpoint
    # "predicted" (the default): among the rules at other quantiles (calibration.CANDIDATE_QUANTILES), the one with the
    # largest predicted intent gain whose fitted-Q predicted retention keeps retention_budget at its interval's lower
    # end, else the rules' own (calibration.choose_by_prediction); with fusion.budget (which keeps the retention at
    # run time) the largest predicted gain of all. "rules": the rules' own setting above.
    select: str = "predicted"
    retention_budget: float = 0.95
    fitted_updates: int = 3000  # the fitted Q evaluation's updates (calibration.fitted_policy_value(s))
    # The predicted retention's discount (null: the task's γ; 1 with prediction_horizon).
    prediction_gamma: Optional[float] = None
    # "joint": every candidate and the task's greedy policy in one fitted Q evaluation (calibration.fitted_policy_values:
    # small networks from scratch on flattened observations, prediction_fits each). "task_copy": one fit per candidate from a
    # copy of the task's Q-network (any observation; ~25x slower). "linear": every policy in closed form, LSTD-Q on
    # random ReLU features of the flattened observations (calibration.linear_policy_values, prediction_fits draws).
    # results/prediction/ compares them.
    retention_estimator: str = "joint"
    prediction_fits: int = 3
    prediction_horizon: Optional[int] = None  # joint: the return within this many steps instead of the discounted one
    # How a candidate's adherence is predicted: "fitted" (the default: r' valued following the candidate, by one more
    # joint fitted Q evaluation; joint estimator only) or "first_order" (Q' one step at a time along the stored states).
    # Chosen on tuning fronts (results/prediction/README.md): it ranks the measured candidates better on 6 of 7.
    adherence_estimator: str = "fitted"

    def __post_init__(self):
        if self.select not in SELECTIONS:
            raise ConfigError(f"fusion.calibration.select must be one of {list(SELECTIONS)}, got {self.select!r}.")
        _finite("fusion.calibration", retention_budget=self.retention_budget)
        if not 0.0 < self.retention_budget <= 1.5:
            raise ConfigError(f"fusion.calibration.retention_budget must lie in (0, 1.5], got {self.retention_budget}.")
        _positive("fusion.calibration", fitted_updates=self.fitted_updates, prediction_fits=self.prediction_fits)
        if self.retention_estimator not in RETENTION_ESTIMATORS:
            raise ConfigError(
                f"fusion.calibration.retention_estimator must be one of {list(RETENTION_ESTIMATORS)}, got "
                f"{self.retention_estimator!r}."
            )
        if self.adherence_estimator not in ADHERENCE_ESTIMATORS:
            raise ConfigError(
                f"fusion.calibration.adherence_estimator must be one of {list(ADHERENCE_ESTIMATORS)}, got "
                f"{self.adherence_estimator!r}."
            )
        if self.adherence_estimator == "fitted" and self.retention_estimator == "task_copy":
            raise ConfigError(
                "fusion.calibration.adherence_estimator=fitted (the default) needs retention_estimator=joint or linear; with "
                f"retention_estimator={self.retention_estimator} set fusion.calibration.adherence_estimator=first_order."
            )
        if self.prediction_horizon is not None:
            _positive("fusion.calibration", prediction_horizon=self.prediction_horizon)
            if self.retention_estimator != "joint":
                raise ConfigError("fusion.calibration.prediction_horizon needs retention_estimator=joint.")
        if self.retention_estimator == "linear" and self.prediction_gamma == 1.0:
            raise ConfigError(
                "fusion.calibration.retention_estimator=linear values discounted returns: prediction_gamma must be < 1 "
                "(or null: the task's γ)."
            )
        if self.prediction_gamma is not None and not 0.0 < self.prediction_gamma <= 1.0:
            raise ConfigError(
                f"fusion.calibration.prediction_gamma must lie in (0, 1] or be null, got {self.prediction_gamma}."
            )
        for name in ("task_entropy", "intent_decides", "task_decides"):
            if not 0.0 < getattr(self, name) < 1.0:
                raise ConfigError(f"fusion.calibration.{name} must lie in (0, 1), got {getattr(self, name)}.")
        _positive("fusion.calibration", slope_factor=self.slope_factor)
        if self.eta_rule not in ("zero", "midpoint"):
            raise ConfigError(f"fusion.calibration.eta_rule must be 'zero' or 'midpoint', got {self.eta_rule!r}.")
        _finite("fusion.calibration", slope_factor=self.slope_factor)


@dataclass
class FusionConfig:
    """Fusion settings. A null temperature, ``η`` or slope is chosen from the stored data by
    :func:`torchrl_fusion.calibration.calibrate_fusion` (``calibrate: true``, the default) or is the paper's
    (:data:`PAPER_FUSION`, ``calibrate: false``); a number given here always wins."""

    calibrate: bool = True
    calibration: CalibrationRules = field(default_factory=CalibrationRules)
    t_task: Optional[float] = None
    t_min: Optional[float] = None
    t_max: Optional[float] = None
    eta: Optional[float] = None
    slope: Optional[float] = None
    static_temperature: Optional[float] = None  # null: T_max / 2, the paper's best static setting
    operator: Any = "geometric"  # a registered operator name, or a _target_ to a FusionOperator
    # Restart the intent model every N steps at run time (transforms.IntentWindow): "snippet" (the default) uses
    # intent.snippet_length, the length it was trained on (none when trained on whole episodes); null: never; or N.
    intent_window: Any = "snippet"
    # Which intent values the fusion reads: "rudder" (the intent model's Q', the paper's), "task_continuation"
    # (r' re-evaluated under the task's greedy policy by fitted Q evaluation, calibration.fit_continuation_intent;
    # fitted once from the stored episodes and kept as checkpoints/intent_continuation.pt) or "auto" (both enter the
    # predicted front and the selection chooses one with the setting; "rudder" where no front compares them: explicit
    # settings, select: rules, adherence_estimator: first_order).
    intent_values: str = "auto"
    continuation_updates: int = 3000
    # A per-episode budget of task advantage (modules.TaskAdvantageBudget) for the fusing methods: the share of the
    # task's value over the floor they keep (e.g. 0.95); "auto": calibration.retention_budget, where the predicted
    # front holds no candidate predicted to keep it and the task rewards most stored steps
    # (pipeline.task_budget.guarded_by_budget); null: none.
    # budget_floor: a failed episode's value in Q's units; null: 0 without a score_floor in the wish's target, else
    # the score floor spread over the longest stored episode (pipeline.task_budget.budget_floor_of).
    budget: Any = "auto"
    budget_floor: Optional[float] = None

    def __post_init__(self):
        if self.intent_values not in INTENT_VALUES:
            raise ConfigError(f"fusion.intent_values must be one of {list(INTENT_VALUES)}, got {self.intent_values!r}.")
        _positive("fusion", continuation_updates=self.continuation_updates)
        window = self.intent_window
        if (
            window is not None
            and window != "snippet"
            and (isinstance(window, bool) or not isinstance(window, int) or window < 1)
        ):
            raise ConfigError(f"fusion.intent_window must be 'snippet', null or a whole number >= 1, got {window!r}.")
        budget = self.budget
        if budget is not None and budget != "auto":
            if isinstance(budget, bool) or not isinstance(budget, (int, float)) or not 0.0 <= budget <= 1.0:
                raise ConfigError(
                    f"fusion.budget must be 'auto', null or a number in [0, 1] (the share of the task's value kept), "
                    f"got {budget!r}."
                )
        _finite("fusion", budget_floor=self.budget_floor)
        _finite("fusion", t_task=self.t_task, t_min=self.t_min, t_max=self.t_max, eta=self.eta, slope=self.slope)
        for name in ("t_task", "t_min", "t_max", "slope", "static_temperature"):
            if getattr(self, name) is not None:
                _positive("fusion", **{name: getattr(self, name)})
