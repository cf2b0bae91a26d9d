"""Choose a fusion setting by its predicted trade-off: the most wish-following candidate whose predicted task retention
stays within a budget, from stored data alone.

Candidates are the rules of :func:`~torchrl_fusion.calibration.calibrate_fusion` at other quantiles — *in how many
conflict states the intent wins at* ``T_min`` (``intent_decides``) and *in how many the task keeps its action at*
``T_max`` (``task_decides``) — so every candidate is scale-free like the rules' own setting, which is one of them.
Each is scored by the first-order intent gain (:func:`~torchrl_fusion.calibration.predict_greedy_fusion`) and the
fitted-Q retention (:func:`~torchrl_fusion.calibration.predict_retention`); with ``adherence="fitted"`` (the
default) also by the intent reward ``r'`` it collects *following* the setting, by the same joint fitted Q evaluation
(:func:`~torchrl_fusion.calibration.fitted_policy_values` with ``r'`` as the reward), which accounts for where the
fused actions lead — the first-order gain trusts ``Q'`` one step at a time.

With ``intent_values`` the candidates come from several sources of the intent's action values (the trained model's
``Q'`` and, for example, its values under the task policy's continuation,
:func:`~torchrl_fusion.calibration.fit_continuation_intent`), each calibrated and fused with its own values, and all
scored in the same joint fits against one reference by the same reward, the trained model's ``r'`` — so the selection
chooses the source with the setting.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping
from dataclasses import asdict, dataclass

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from tqdm import tqdm

from torchrl_fusion.calibration.horizon_value import fitted_policy_values
from torchrl_fusion.calibration.linear_value import linear_policy_values
from torchrl_fusion.calibration.policy_value import PolicyValueEstimate, predict_retention
from torchrl_fusion.calibration.prediction import predict_greedy_fusion, replay_fused_log_prob, shifted_intent_reward
from torchrl_fusion.calibration.stored_values import stored_action_values
from torchrl_fusion.calibration.temperatures import DEFAULT_RULES, calibrate_fusion
from torchrl_fusion.calibration.transitions import greedy_probabilities
from torchrl_fusion.evaluation.statistics import bootstrap_mean_interval
from torchrl_fusion.modules.actions import action_to_index
from torchrl_fusion.modules.keys import FusionKeys

__all__ = [
    "ADHERENCE_ESTIMATORS",
    "CANDIDATE_QUANTILES",
    "CandidatePrediction",
    "choose_by_prediction",
    "predicted_front",
]

CANDIDATE_QUANTILES = {"intent_decides": (0.5, 0.75, 0.9), "task_decides": (0.75, 0.5)}
"""The candidates' quantiles (their product: 6 settings, the rules' default ``(0.5, 0.75)`` among them)."""


@dataclass(frozen=True)
class CandidatePrediction:
    """One candidate setting and what is predicted for it.

    Attributes:
        settings (dict): ``t_task``, ``t_min``, ``t_max``, ``eta``, ``slope``.
        quantiles (dict): the ``intent_decides`` and ``task_decides`` it was calibrated with.
        intent_gain (float): the first-order intent gain (units of ``Q'``; larger follows the wish more).
        overturned (float): the share of stored steps where the greedy fused action is not the task's.
        retention (float): the fitted-Q retention of the greedy fused policy (``None`` where undefined).
        retention_interval (tuple): its 95 % bootstrap interval over the stored episodes.
        intent_value (float, optional): with ``adherence="fitted"``, the fitted-Q value of ``r'`` following the
            candidate minus following the task's greedy policy, at the stored episodes' first states (units of ``Q'``).
        intent_value_interval (tuple, optional): its 95 % bootstrap interval over the stored episodes.
        intent_values (str, optional): the name of the intent action values the candidate fuses, where the front
            compared several (:func:`predicted_front`'s ``intent_values``); ``None`` for the intent module's own.
    """

    settings: dict
    quantiles: dict
    intent_gain: float
    overturned: float
    retention: float | None
    retention_interval: tuple[float, float]
    intent_value: float | None = None
    intent_value_interval: tuple[float, float] | None = None
    intent_values: str | None = None

    @property
    def adherence(self) -> float:
        """What the selection maximises: :attr:`intent_value` where it was fitted, else :attr:`intent_gain`."""
        return self.intent_gain if self.intent_value is None else self.intent_value

    def to_dict(self) -> dict:
        return asdict(self)


def predicted_front(
    episodes: TensorDictBase,
    task_module: TensorDictModuleBase,
    intent_module: TensorDictModuleBase,
    *,
    gamma: float,
    quantiles: dict | None = None,
    keys: FusionKeys | None = None,
    action_space: str = "categorical",
    intent_window: int | None = None,
    fusion: str = "geometric",
    progress: bool = True,
    fitting: dict | None = None,
    estimator: str = "joint",
    adherence: str = "fitted",
    intent_values: Mapping[str, TensorDictModuleBase] | None = None,
    **rules,
) -> list[CandidatePrediction]:
    """Every candidate setting with its predicted intent gain and retention (no environment step).

    Args:
        episodes (TensorDictBase): ``[K, T]`` padded stored, scored episodes (as :func:`calibrate_fusion` reads them)
            with ``("next", "reward")``, ``("next", "terminated")`` and the next observations.
        task_module, intent_module: as :func:`calibrate_fusion`.

    Keyword Args:
        gamma (float): the task's discount.
        quantiles (dict, optional): ``{"intent_decides": [...], "task_decides": [...]}``; their product is the
            candidate set. Defaults to :data:`CANDIDATE_QUANTILES`.
        keys, action_space, intent_window: as :func:`calibrate_fusion`.
        fusion (str, optional): the fusion operator. Defaults to ``"geometric"``.
        progress (bool, optional): a tqdm bar over the candidates. Defaults to ``True``.
        fitting (dict, optional): passed to the retention estimator (``updates`` …; ``horizon`` for ``"joint"``).
        estimator (str, optional): how the retention is estimated. ``"joint"`` (default): one
            :func:`~torchrl_fusion.calibration.fitted_policy_values` for every candidate and the reference at once
            (small networks trained from scratch on flattened observations, ``fitting["fits"]`` each), discounted by
            ``gamma``, or within ``fitting["horizon"]`` steps when given. ``"task_copy"``: one
            :func:`~torchrl_fusion.calibration.fitted_policy_value` per candidate, each from a copy of the task's
            Q-network (any observation; about 25 times slower on the grid). ``"linear"``: every policy in closed form,
            :func:`~torchrl_fusion.calibration.linear_policy_values` (``fitting["fits"]`` draws of random features;
            discounted only), the task reward and ``r'`` in the same solve.
        adherence (str, optional): ``"fitted"`` (default; joint or linear estimator): the candidates are ranked by
            :attr:`CandidatePrediction.intent_value`, ``r'`` valued by one more joint fit (the same policies, ``r'`` as
            the reward; with ``"linear"``, a second right-hand side of the same solve). ``"first_order"``: by the first-order intent gain (needed with ``estimator="task_copy"``).
        intent_values (Mapping[str, TensorDictModuleBase], optional): named modules writing the intent's action values
            the fusion may read instead of ``intent_module``'s (e.g. ``{"rudder": intent_module,
            "task_continuation": continuation}``): every candidate quantile pair is calibrated and fused with each, and
            all of them are valued in the same fits, their adherence by ``intent_module``'s ``r'`` (the trained model's
            account of the wish; ``adherence="fitted"`` only: a first-order gain is in each source's own units). The
            candidates come in the mapping's order, each with :attr:`CandidatePrediction.intent_values` set. Defaults
            to ``None``: ``intent_module``'s own values only.
        **rules: the other rule constants (``task_entropy``, ``slope_factor``, ``eta_rule``).
    """
    if adherence not in ADHERENCE_ESTIMATORS:
        raise ValueError(f"adherence must be one of {list(ADHERENCE_ESTIMATORS)}, got {adherence!r}.")
    if adherence == "fitted" and estimator not in ("joint", "linear"):
        raise ValueError(
            "adherence='fitted' (the default) needs estimator='joint' or 'linear'; pass adherence='first_order'."
        )
    quantiles = {**CANDIDATE_QUANTILES, **(quantiles or {})}
    unknown = set(quantiles) - set(CANDIDATE_QUANTILES)
    if unknown:
        raise ValueError(f"quantiles may name intent_decides and task_decides only, got {sorted(unknown)}.")
    rules = {k: v for k, v in rules.items() if k not in CANDIDATE_QUANTILES}
    keys = keys if keys is not None else FusionKeys()
    if intent_values is not None and not intent_values:
        raise ValueError("intent_values names no module; pass None for the intent module's own values.")
    if intent_values is not None and adherence != "fitted":
        raise ValueError(
            "intent_values compares sources by the fitted intent value (adherence='fitted'); a first-order gain is in "
            "each source's own units."
        )
    sources = {None: intent_module} if intent_values is None else dict(intent_values)
    values = stored_action_values(episodes, task_module, intent_module, keys=keys, window=intent_window)
    q, qi, legal, valid = values
    actions = action_to_index(episodes.get(keys.action), action_space, episodes.batch_size, q.shape[-1], "action")
    legal = legal | ~valid.unsqueeze(-1)
    pairs = list(itertools.product(quantiles["intent_decides"], quantiles["task_decides"]))
    candidates, task_temperature = [], None  # T_φ reads only the task's values: searched once for every candidate
    for name, module in sources.items():
        if module is not intent_module:
            source_values = stored_action_values(
                episodes, task_module, module, keys=keys, window=intent_window, task_values=q
            )
        else:
            source_values = values
        q_source = source_values[1]
        for intent_decides, task_decides in pairs:
            calibration = calibrate_fusion(
                episodes,
                task_module,
                module,
                keys=keys,
                action_space=action_space,
                intent_window=intent_window,
                action_values=source_values,
                task_temperature=task_temperature,
                **{**DEFAULT_RULES, **rules, "intent_decides": intent_decides, "task_decides": task_decides},
            )
            task_temperature = calibration.t_task
            settings = calibration.fusion_settings()
            first_order = predict_greedy_fusion(q, q_source, legal, valid, actions, **settings, fusion=fusion)
            log_prob, _ = replay_fused_log_prob(
                q.double(), q_source.double(), legal, valid, actions, **settings, fusion=fusion
            )
            quantiles_of = {"intent_decides": intent_decides, "task_decides": task_decides}
            candidates.append((settings, quantiles_of, first_order, log_prob, name))
    log_probs = [c[3] for c in candidates]
    fitted = [(None, None)] * len(candidates)
    if estimator == "linear":  # closed form: one solve per policy serves the task reward and r' alike
        rewards = [episodes.get(("next", "reward")).reshape(episodes.shape)]
        if adherence == "fitted":
            rewards.append(shifted_intent_reward(qi, legal, valid, actions))
        values = linear_policy_values(
            episodes,
            _greedy_policies(log_probs, q, legal),
            actions,
            valid,
            observation_keys=list(task_module.in_keys),
            gamma=gamma,
            reward=torch.stack(rewards),
            **dict(fitting or {}),
        )  # [R, P + 1, fits, K]
        estimates = [PolicyValueEstimate(candidate=v, reference=values[0, -1]) for v in values[0, :-1]]
        if adherence == "fitted":
            intent = values[1].mean(1)  # [P + 1, K]: each policy's r' value per stored episode, over the draws
            fitted = [bootstrap_mean_interval(v - intent[-1]) for v in intent[:-1]]
    else:
        estimates = _retention_estimates(
            episodes, task_module, log_probs, q, legal, actions, valid, gamma, estimator, fitting, progress
        )
    if adherence == "fitted" and estimator == "joint":
        # A fit of its own, not a second head on the retention's networks (fitted_policy_values with a [2, K, T]
        # reward): sharing them lost the grid mixed tuning front's choice (results/prediction/shared_heads.md).
        values = fitted_policy_values(
            episodes,
            _greedy_policies(log_probs, q, legal),
            actions,
            valid,
            observation_keys=list(task_module.in_keys),
            gamma=gamma,
            reward=shifted_intent_reward(qi, legal, valid, actions),
            **dict(fitting or {}),
        ).mean(1)  # [P + 1, K]: each policy's r' value per stored episode, over the fits
        fitted = [bootstrap_mean_interval(v - values[-1]) for v in values[:-1]]
    return [
        CandidatePrediction(
            settings=settings,
            quantiles=quantiles_of,
            intent_gain=first_order.intent_gain,
            overturned=first_order.overturned,
            retention=estimate.retention(),
            retention_interval=estimate.retention_interval(),
            intent_value=value,
            intent_value_interval=interval,
            intent_values=name,
        )
        for (settings, quantiles_of, first_order, _, name), estimate, (value, interval) in zip(
            candidates, estimates, fitted
        )
    ]


ADHERENCE_ESTIMATORS = ("first_order", "fitted")
"""What :func:`predicted_front`'s ``adherence`` may name."""


def _greedy_policies(log_probs, q, legal) -> torch.Tensor:
    """``[P + 1, K, T, n]``: each candidate's greedy fused policy, then the task's greedy policy (the reference)."""
    return torch.stack([greedy_probabilities(lp, legal) for lp in log_probs] + [greedy_probabilities(q, legal)])


def _retention_estimates(
    episodes, task_module, log_probs, q, legal, actions, valid, gamma, estimator, fitting, progress
):
    """One :class:`PolicyValueEstimate` per candidate's greedy fused policy, against the task's greedy policy."""
    fitting = dict(fitting or {})
    if estimator == "joint":
        # Every candidate and the reference in one fit: P small value networks trained side by side.
        policies = _greedy_policies(log_probs, q, legal)
        values = fitted_policy_values(
            episodes, policies, actions, valid, observation_keys=list(task_module.in_keys), gamma=gamma, **fitting
        )
        return [PolicyValueEstimate(candidate=v, reference=values[-1]) for v in values[:-1]]  # [fits, K] each
    if estimator != "task_copy":
        raise ValueError(f"estimator must be 'joint', 'linear' or 'task_copy', got {estimator!r}.")
    estimates, reference = [], None
    for log_prob in tqdm(log_probs, desc="predicted retention", disable=not progress):
        estimate = predict_retention(
            episodes,
            task_module,
            log_prob.to(torch.get_default_dtype()),
            q,
            legal,
            actions,
            valid,
            gamma=gamma,
            reference=reference,
            **fitting,
        )
        reference = estimate.reference
        estimates.append(estimate)
    return estimates


def choose_by_prediction(
    front: list[CandidatePrediction], budget: float = 0.95, *, guarded: bool = False
) -> tuple[CandidatePrediction, bool]:
    """The candidate with the largest predicted adherence (:attr:`CandidatePrediction.adherence`: the fitted intent
    value where there is one, else the first-order intent gain) among those whose predicted retention keeps ``budget``
    with confidence — the lower end of its 95 % interval at least ``budget``; where none does, the candidate that gives
    the intent the least say (the lowest ``intent_decides``, then the highest ``task_decides``: the rules' own setting
    among :data:`CANDIDATE_QUANTILES`), of the front's first source of intent values
    (:attr:`CandidatePrediction.intent_values`).

    The interval's lower end, not the point estimate, so that a prediction too uncertain to rank the candidates (Pong's
    50-step snippets of 1000-step games: intervals as wide as ``[0.57, 10.4]``) falls back to the cautious setting
    instead of choosing on noise. Both the bound and the fallback were set on the tuning fronts of
    ``results/prediction/README.md`` (grid and Highway, seeds 900–901), where they choose as the point estimate did.

    With ``guarded=True`` the fused policy's retention is kept at run time instead — by a task-advantage budget
    (:class:`~torchrl_fusion.modules.TaskAdvantageBudget`), which the predicted retention does not model — so the
    candidate with the largest predicted adherence is chosen, whatever its predicted retention (``within_budget`` is
    then ``True``).

    Returns:
        ``(chosen, within_budget)``.

    Examples:
        >>> def c(gain, kept, low=None, intent_decides=0.5, task_decides=0.75):
        ...     low = kept if low is None else low
        ...     quantiles = {"intent_decides": intent_decides, "task_decides": task_decides}
        ...     return CandidatePrediction({}, quantiles, gain, 0.0, kept, (low, kept))
        >>> chosen, ok = choose_by_prediction([c(0.1, 0.99), c(0.3, 0.96, 0.955, 0.9), c(0.5, 0.8, 0.7, 0.9, 0.5)])
        >>> chosen.intent_gain, ok
        (0.3, True)
        >>> chosen, ok = choose_by_prediction([c(0.1, 0.99, 0.9), c(0.3, 1.4, 0.6, 0.9)])  # too uncertain: the cautious one
        >>> chosen.intent_gain, ok
        (0.1, False)
        >>> choose_by_prediction([c(0.1, 0.99, 0.9), c(0.3, 1.4, 0.6, 0.9)], guarded=True)[0].intent_gain
        0.3
    """
    if not front:
        raise ValueError("choose_by_prediction got no candidate.")
    if not 0.0 < budget <= 1.5:
        raise ValueError(f"the retention budget must lie in (0, 1.5], got {budget}.")
    defined = [c for c in front if c.retention is not None]
    if not defined:
        raise ValueError("no candidate has a defined predicted retention (the reference's predicted return is 0).")
    if guarded:
        return max(front, key=lambda c: c.adherence), True
    within = [c for c in defined if c.retention_interval[0] >= budget]
    if within:
        return max(within, key=lambda c: c.adherence), True
    first_source = [c for c in front if c.intent_values == front[0].intent_values]
    return min(first_source, key=lambda c: (c.quantiles["intent_decides"], -c.quantiles["task_decides"])), False
