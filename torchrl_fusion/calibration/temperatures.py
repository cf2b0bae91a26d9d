"""Fusion temperatures from stored data alone: ``T_φ``, ``T_min``, ``T_max``, ``η`` and the slope ``m``.

Nothing here steps an environment. The inputs are stored episodes (observations, the actions taken,
the action masks and one user score per episode) and the two trained modules; every quantity below is
computed by replaying the intent model along the stored actions, as :class:`~torchrl_fusion.modules.FusedActor`
would run it, and the task network on the stored observations.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from torchrl_fusion._checks import check_finite_float
from torchrl_fusion.calibration.prediction import shifted_intent_reward
from torchrl_fusion.calibration.stored_values import stored_action_values
from torchrl_fusion.modules.actions import action_to_index
from torchrl_fusion.modules.keys import FusionKeys

__all__ = ["DEFAULT_RULES", "FusionCalibration", "RULES_CHOSEN_ON", "calibrate_fusion"]


DEFAULT_RULES = {
    "task_entropy": 0.5,
    "intent_decides": 0.5,
    "task_decides": 0.75,
    "slope_factor": 0.3,
    "eta_rule": "zero",
}
"""The rules' constants (:func:`calibrate_fusion`'s defaults, and the config's ``fusion.calibration``)."""


RULES_CHOSEN_ON = (
    "evaluation seeds 900-901 (2 x 100 episodes), grid Table 2 x 3 and Pong Table 5; results/calibration_rules.md"
)
"""Where the rules' default constants were chosen: never on a reported seed."""


@dataclass
class FusionCalibration:
    """The fusion settings chosen by :func:`calibrate_fusion`, with what was measured to choose them.

    Attributes:
        t_task (float): ``T_φ``.
        t_min (float): ``T_min``, the sharpest intent temperature (the intent decides).
        t_max (float): ``T_max``, the flattest (the task decides).
        eta (float): ``η``, the accumulated intent reward at which the sigmoid is half-way.
        slope (float): the sigmoid's slope ``m``.
        measured (dict): the statistics behind the choice (see :func:`calibrate_fusion`), all plain floats/ints.
        rules (dict): the rule's constants (target entropy, quantiles, slope factor).
    """

    t_task: float
    t_min: float
    t_max: float
    eta: float
    slope: float
    measured: dict = field(default_factory=dict)
    rules: dict = field(default_factory=dict)

    def fusion_settings(self) -> dict[str, float]:
        """The five settings under the names of the ``fusion`` config section."""
        return {"t_task": self.t_task, "t_min": self.t_min, "t_max": self.t_max, "eta": self.eta, "slope": self.slope}

    def to_dict(self) -> dict:
        return asdict(self)


def _normalized_entropy(values: torch.Tensor, legal: torch.Tensor, temperature: float) -> torch.Tensor:
    log_prob = torch.log_softmax((values / temperature).masked_fill(~legal, -math.inf), -1)
    entropy = -(log_prob.exp() * log_prob.masked_fill(~legal, 0.0)).sum(-1)
    return entropy / legal.sum(-1).double().log()


def _temperature_for_entropy(values: torch.Tensor, legal: torch.Tensor, target: float, scale: float) -> float:
    """The ``T`` (bisection in ``log T``) at which the mean normalised entropy of ``softmax(values / T)`` is ``target``.

    The search runs over ``T / scale``, so multiplying ``values`` and ``scale`` by ``c`` multiplies the result by ``c``.
    """
    low, high = math.log(1e-6), math.log(1e6)
    for _ in range(100):
        middle = 0.5 * (low + high)
        if float(_normalized_entropy(values, legal, scale * math.exp(middle)).mean()) < target:
            low = middle
        else:
            high = middle
    return scale * math.exp(0.5 * (low + high))


def _quantiles(values: torch.Tensor, qs=(0.1, 0.25, 0.5, 0.75, 0.9)) -> dict[str, float]:
    values = values.double()
    at = torch.quantile(values, torch.tensor(qs, dtype=torch.float64)).tolist()  # one sort for all (equal bit for bit)
    return {f"q{int(q * 100):02d}": value for q, value in zip(qs, at)}


def _split_by_score(scores: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The high- and low-scored episodes: the top and bottom quartiles (for binary or tied scores: above / at or
    below the shared quartile value, or at / below the maximum)."""
    low_q, high_q = float(torch.quantile(scores.double(), 0.25)), float(torch.quantile(scores.double(), 0.75))
    if high_q > low_q:
        return scores >= high_q, scores <= low_q
    if bool((scores > high_q).any()):
        return scores > high_q, scores <= high_q
    return scores >= high_q, scores < high_q


def _rank_auc(high: torch.Tensor, low: torch.Tensor) -> float:
    """``P(g_high > g_low) + P(tie) / 2`` over all pairs: how well ``g`` orders liked above disliked episodes."""
    diff = high.reshape(-1, 1) - low.reshape(1, -1)
    return float((diff > 0).double().mean() + 0.5 * (diff == 0).double().mean())


def check_rules(task_entropy: float, intent_decides: float, task_decides: float, slope_factor: float, eta_rule: str):
    """Refuses rule constants outside their ranges, naming the constant (every calibration's first step)."""
    for name, value in (
        ("task_entropy", task_entropy),
        ("intent_decides", intent_decides),
        ("task_decides", task_decides),
    ):
        if not 0.0 < float(value) < 1.0:
            raise ValueError(f"{name} must lie in (0, 1), got {value}.")
    if not (math.isfinite(slope_factor) and slope_factor > 0):
        raise ValueError(f"slope_factor must be a positive number, got {slope_factor}.")
    if eta_rule not in ("zero", "midpoint"):
        raise ValueError(f"eta_rule must be 'zero' or 'midpoint', got {eta_rule!r}.")


def _episode_scores(episodes: TensorDictBase, score_key: str) -> torch.Tensor:
    """One score per stored episode (its first step's), checked finite."""
    scores = episodes.get(score_key).reshape(episodes.shape[0], -1)[:, 0].double()
    if not bool(torch.isfinite(scores).all()):
        raise ValueError(f"the episodes' {score_key!r} holds NaN or Inf.")
    return scores


def schedule_rules(
    shifted: torch.Tensor, steps: torch.Tensor, scores: torch.Tensor, slope_factor: float, eta_rule: str
) -> tuple[float, float, dict]:
    """Rules 3 and 4 of :func:`calibrate_fusion`, shared by every action space: the slope ``m`` and ``η`` from the
    shifted rewards ``r'`` ``[K, T]`` (0 on padded steps) along the stored actions.

    ``m = slope_factor / median |r'|`` over ``steps`` (``[K, T]``, the steps with a choice), ``η`` 0 or the midpoint of
    the high- and low-scored episodes' median final ``g``. Returns ``(m, η, measured)``, ``measured`` with the ``|r'|``
    and final-``g`` quantiles, ``g_auc`` and ``eta_midpoint``.
    """
    magnitude = shifted.abs()[steps]
    magnitude = magnitude[magnitude > 0]
    if magnitude.numel() == 0:
        raise ValueError(
            "every stored step has r'(a_t) = 0 (the intent values do not depend on the action taken); "
            "the slope m cannot be calibrated."
        )
    slope = slope_factor / float(magnitude.median())
    final_g = shifted.sum(-1)
    high, low = _split_by_score(scores)
    if not bool(high.any()) or not bool(low.any()):
        raise ValueError(
            f"all {len(scores)} scored episodes have the same score ({float(scores[0])}): η cannot be set "
            f"from liked against disliked episodes; score more varied episodes."
        )
    midpoint = 0.5 * (float(final_g[high].median()) + float(final_g[low].median()))
    measured = {
        "abs_shifted_reward": _quantiles(magnitude),
        "high_scored": int(high.sum()),
        "low_scored": int(low.sum()),
        "final_g_high": _quantiles(final_g[high]),
        "final_g_low": _quantiles(final_g[low]),
        "g_auc": _rank_auc(final_g[high], final_g[low]),
        "eta_midpoint": midpoint,
    }
    return slope, midpoint if eta_rule == "midpoint" else 0.0, measured


@torch.no_grad()
def calibrate_fusion(
    episodes: TensorDictBase,
    task_module: TensorDictModuleBase,
    intent_module: TensorDictModuleBase,
    *,
    score_key: str = "score",
    task_entropy: float = DEFAULT_RULES["task_entropy"],
    intent_decides: float = DEFAULT_RULES["intent_decides"],
    task_decides: float = DEFAULT_RULES["task_decides"],
    slope_factor: float = DEFAULT_RULES["slope_factor"],
    eta_rule: str = DEFAULT_RULES["eta_rule"],
    keys: FusionKeys | None = None,
    action_space: str = "categorical",
    mask_key: str = "mask",
    intent_window: int | None = None,
    action_values: tuple[torch.Tensor, ...] | None = None,
    task_temperature: float | None = None,
) -> FusionCalibration:
    """Chooses the dynamic-fusion settings from stored, scored episodes and the two trained modules; no env step.

    Every rule is stated in units of the measured values, so each setting is scale-free: multiplying ``Q`` by ``c``
    multiplies ``T_φ`` by ``c`` and leaves the intent settings unchanged; multiplying ``Q'`` by ``c`` multiplies
    ``T_min``, ``T_max`` and ``η`` by ``c``, divides ``m`` by ``c``, and leaves ``T_φ`` unchanged.

    The rules, over the valid steps of ``episodes`` and their legal actions:

    1. ``T_φ``: the temperature at which the task policy's normalised entropy ``H(π_φ) / log |legal|``, averaged
       over the stored states, equals ``task_entropy`` (0.5: half-way between greedy and uniform). A temperature
       only means something against the spread of ``Q``; an entropy target fixes it without naming the spread's
       scale or the number of actions.
    2. ``T_min`` and ``T_max`` from *who decides*. Greedy geometric fusion picks
       ``argmax_a Q(a) + λ Q'(a)`` with ``λ = T_φ / T_ψ``. In a state where the intent prefers another action
       than the task (a *conflict state*), the fused action leaves the task's greedy action ``a₀`` exactly when
       ``λ > λ* = min_{a: Q'(a) > Q'(a₀)} (Q(a₀) − Q(a)) / (Q'(a) − Q'(a₀))``. So ``λ*``'s distribution over the
       stored conflict states says, for every ``T_ψ``, in which fraction of them the intent wins.
       ``T_min = T_φ / quantile(λ*, intent_decides)``: at the sharpest temperature the intent wins in
       ``intent_decides`` (half) of the conflict states — those where the task cares least; ``T_max = T_φ /
       quantile(λ*, 1 − task_decides)``: at the flattest, the task keeps its action in ``task_decides`` (three
       quarters) of them. Dynamic fusion then moves between "the wish decides where the task hardly cares" and "the
       task decides almost everywhere", which is what ``T_ψ``'s range is for.
    3. ``m``: ``slope_factor / u`` with ``u`` the median ``|r'_t(a_t)|`` along the stored episodes, where
       ``r'_t(a_t) = Q'_t(a_t) − mean_{a legal} Q'_t(a)`` is the shifted redistributed reward that ``g`` adds up:
       ``g`` is measured in typical steps, so the schedule's reaction does not depend on the intent model's scale.
       With ``slope_factor = 0.3``, one typical step against the intent at ``g = η`` lowers the sigmoid from 0.5 to
       0.43; a run of a few such steps takes ``T_ψ`` most of the way to ``T_min``.
    4. ``η`` (``eta_rule="zero"``, the default): 0, the neutral point of ``g`` whatever its scale, since ``r'`` is an
       advantage over the legal actions' mean: below it the episode has so far taken actions the intent model
       rates below average, and the intent sharpens. ``eta_rule="midpoint"``: the midpoint of the median final
       ``g`` of the high-scored (top quartile of scores) and low-scored (bottom quartile) stored episodes; it is
       always measured (``measured["eta_midpoint"]``), with ``g_auc``, which says how well ``g`` separates them.

    The constants were chosen once, on evaluation seeds 900–901 (never the reported seeds), on the grid's three wishes
    and Pong (``results/calibration_rules.md`` in the repository lists the candidates and their outcomes).

    What it measured is in :attr:`FusionCalibration.measured`: ``Q``/``Q'`` spreads over legal actions (mean and
    quantiles), the conflict fraction, ``λ*`` quantiles, the entropies of both policies at the chosen temperatures,
    ``|r'|`` quantiles, final-``g`` quantiles of high- and low-scored episodes and ``g_auc`` (the probability that a
    high-scored episode ends with a larger ``g`` than a low-scored one: 0.5 means ``g`` does not tell them apart,
    and then ``η`` means little).

    Args:
        episodes (TensorDictBase): ``[K, T]`` padded stored episodes with ``mask_key`` and ``score_key``
            (one score per episode, repeated over its steps as :meth:`TrajectoryStorage.episodes` returns it),
            e.g. the labelled episodes of the intent stage.
        task_module (TensorDictModuleBase): writes ``Q`` at ``keys.action_value``.
        intent_module (TensorDictModuleBase): writes ``Q'`` at ``keys.intent_action_value`` (step mode).

    Keyword Args:
        score_key (str, optional): the episodes' score entry. Defaults to ``"score"``.
        task_entropy (float, optional): rule 1's target in (0, 1). Defaults to 0.5.
        intent_decides (float, optional): rule 2's share of conflict states the intent wins at ``T_min``.
            Defaults to 0.5.
        task_decides (float, optional): rule 2's share the task keeps at ``T_max``. Defaults to 0.75.
        slope_factor (float, optional): rule 3's ``m · u``. Defaults to 0.3.
        eta_rule (str, optional): rule 4, ``"zero"`` (default) or ``"midpoint"``.
        keys (FusionKeys, optional): the fusion keys (``action_value``, ``intent_action_value``, ``action_mask``).
        action_space (str, optional): the stored actions' encoding, ``"categorical"`` or ``"one_hot"``.
        mask_key (str, optional): the valid-step mask of the padded episodes. Defaults to ``"mask"``.
        intent_window (int, optional): the intent model restarts every ``intent_window`` steps, as it will at run
            time under :class:`~torchrl_fusion.transforms.IntentWindow`. Defaults to ``None`` (whole episodes).
        action_values (tuple, optional): ``(q_task, q_intent, legal, valid)`` from :func:`stored_action_values` on
            the same episodes and modules, to calibrate several rule settings without replaying the intent model
            again (:func:`~torchrl_fusion.calibration.predicted_front`).
        task_temperature (float, optional): ``T_φ`` from an earlier call on the same episodes and task module with the
            same ``task_entropy`` (rule 1 reads nothing else), to skip its search. Defaults to ``None``: searched.

    Returns:
        a :class:`FusionCalibration`.

    Examples:
        >>> from torchrl_fusion.testing import LineWorldEnv
        >>> from tensordict.nn import TensorDictModule
        >>> from torchrl_fusion.data import TrajectoryStorage
        >>> torch.manual_seed(0)  # doctest: +ELLIPSIS
        <torch._C.Generator object at ...>
        >>> storage = TrajectoryStorage(1_000)
        >>> for _ in range(8):
        ...     _ = storage.extend(LineWorldEnv(length=6).rollout(20, break_when_any_done=True))
        >>> storage.set_scores(storage.episode_ids, torch.arange(8.0))
        >>> task = TensorDictModule(torch.nn.Linear(6, 3), ["observation"], ["action_value"])
        >>> intent = TensorDictModule(torch.nn.Linear(6, 3), ["observation"], ["intent_action_value"])
        >>> calibration = calibrate_fusion(storage.episodes(storage.episode_ids), task, intent)
        >>> 0 < calibration.t_min <= calibration.t_max
        True
    """
    check_rules(task_entropy, intent_decides, task_decides, slope_factor, eta_rule)
    if episodes.batch_size.numel() == 0:
        raise ValueError("calibrate_fusion got no stored episode (an empty storage or selection).")
    if score_key not in episodes.keys():
        raise KeyError(
            f"the episodes have no {score_key!r} entry: calibration needs scored episodes (set scores on the "
            f"storage, or label them as the intent stage does)."
        )
    keys = keys if keys is not None else FusionKeys()
    if action_values is None:
        action_values = stored_action_values(
            episodes, task_module, intent_module, keys=keys, mask_key=mask_key, window=intent_window
        )
    q_task, q_intent, legal, valid = action_values
    for name, values in (("task action values Q", q_task), ("intent action values Q'", q_intent)):
        if not bool(torch.isfinite(values.masked_fill(~legal, 0.0)[valid]).all()):
            raise ValueError(f"the {name} hold NaN or Inf on stored states; calibration needs finite values.")
    q_task, q_intent = q_task.double(), q_intent.double()

    # Steps where a choice exists (at least two legal actions).
    choice = valid & (legal.sum(-1) >= 2)
    if not bool(choice.any()):
        raise ValueError("no stored step has two or more legal actions; there is nothing to calibrate.")
    q, qi, lg = q_task[choice], q_intent[choice], legal[choice]
    spread = q.masked_fill(~lg, -math.inf).amax(-1) - q.masked_fill(~lg, math.inf).amin(-1)
    intent_spread = qi.masked_fill(~lg, -math.inf).amax(-1) - qi.masked_fill(~lg, math.inf).amin(-1)
    if float(spread.max()) <= 0:
        raise ValueError(
            "the task action values Q are the same for every legal action on every stored state "
            "(zero spread): the task policy is uniform at any T_φ and cannot be calibrated."
        )
    if float(intent_spread.max()) <= 0:
        raise ValueError(
            "the intent action values Q' are the same for every legal action on every stored state "
            "(zero spread): the intent model learned nothing to fuse (check the scores and its training)."
        )

    # Rule 1: T_φ from the task policy's mean normalised entropy.
    if task_temperature is None:
        t_task = _temperature_for_entropy(q, lg, task_entropy, float(spread.mean()))
    else:
        t_task = check_finite_float(task_temperature, "task_temperature")
        if t_task <= 0:
            raise ValueError(f"task_temperature must be > 0, got {t_task}.")

    # Rule 2: λ* per conflict state.
    greedy = q.masked_fill(~lg, -math.inf).argmax(-1, keepdim=True)
    q_greedy, qi_greedy = q.gather(-1, greedy), qi.gather(-1, greedy)
    better = lg & (qi > qi_greedy)
    ratio = ((q_greedy - q) / (qi - qi_greedy).clamp_min(1e-300)).masked_fill(~better, math.inf)
    lam = ratio.amin(-1)
    conflict = torch.isfinite(lam)
    if not bool(conflict.any()):
        raise ValueError(
            "the intent model never prefers another action than the task policy on the stored states: "
            "fusion would change nothing, and T_min / T_max cannot be calibrated."
        )
    lam = lam[conflict]
    lam_hi, lam_lo = float(torch.quantile(lam, intent_decides)), float(torch.quantile(lam, 1.0 - task_decides))
    # λ* = 0 only where the task has tied greedy actions; keep temperatures finite.
    lam_hi = max(lam_hi, 1e-12 * t_task)
    lam_lo = min(max(lam_lo, 1e-12 * t_task), lam_hi)
    t_min, t_max = t_task / lam_hi, t_task / lam_lo

    # Rules 3 and 4: r' and g along the stored actions.
    num_actions = q_intent.shape[-1]
    action = action_to_index(
        episodes.get(keys.action), action_space, episodes.batch_size, num_actions, repr(keys.action)
    )
    shifted = shifted_intent_reward(q_intent, legal, valid, action)
    slope, eta, schedule_measured = schedule_rules(
        shifted, choice, _episode_scores(episodes, score_key), slope_factor, eta_rule
    )

    steps = int(choice.sum())
    measured = {
        "episodes": int(episodes.shape[0]),
        "steps": steps,
        "task_spread": {"mean": float(spread.mean()), **_quantiles(spread)},
        "intent_spread": {"mean": float(intent_spread.mean()), **_quantiles(intent_spread)},
        "conflict_fraction": float(conflict.sum()) / steps,
        "lambda_star": _quantiles(lam),
        "task_entropy_at_t_task": float(_normalized_entropy(q, lg, t_task).mean()),
        "intent_entropy_at_t_min": float(_normalized_entropy(qi, lg, t_min).mean()),
        "intent_entropy_at_t_max": float(_normalized_entropy(qi, lg, t_max).mean()),
        **schedule_measured,
    }
    rules = {
        "task_entropy": task_entropy,
        "intent_decides": intent_decides,
        "task_decides": task_decides,
        "slope_factor": slope_factor,
        "eta_rule": eta_rule,
    }
    measured["intent_window"] = intent_window
    return FusionCalibration(
        t_task=t_task, t_min=t_min, t_max=t_max, eta=eta, slope=slope, measured=measured, rules=rules
    )
