"""The fusion settings a run evaluates with: explicit ones from the config, the rest calibrated from the stored data.

``fusion.calibrate: true`` (the default): every null of ``fusion.{t_task, t_min, t_max, eta, slope}`` is chosen by
:func:`~torchrl_fusion.calibration.calibrate_fusion` on the episodes the intent stage labelled (the same draw, the same
scores) under the run's task and intent checkpoints; no environment is stepped. The choice and everything it measured go
to ``run.dir/calibration.json``, which later evaluations reuse while its inputs (the two checkpoints' SHA-256, the intent
section, the rules) are unchanged, so a run directory published without its trajectory storage still evaluates.
``fusion.calibrate: false``: a null setting is the paper's (:data:`~torchrl_fusion.pipeline.config.PAPER_FUSION`).

``fusion.calibration.select: predicted`` (the default) chooses among the rules at other quantiles
(:func:`~torchrl_fusion.calibration.predicted_front`): the candidate with the largest predicted intent gain whose
fitted-Q predicted retention keeps ``fusion.calibration.retention_budget`` at its 95 % interval's lower end, else the
rules' own setting (:func:`~torchrl_fusion.calibration.choose_by_prediction`); ``calibration.json`` then holds the
whole predicted front and which candidate was chosen (20–60 s on a 2-core CPU: one joint fitted Q evaluation).
Under a task-advantage budget (``fusion.budget``: a number, or ``auto``, the default, where no candidate is predicted
within ``retention_budget`` and the task rewards most stored steps) the budget keeps the retention at run time, and the candidate with the largest predicted
adherence is chosen whatever its predicted retention (:func:`~torchrl_fusion.pipeline.task_budget.guarded_by_budget`).
``select: rules`` keeps the rules' own setting without a prediction. With ``fusion.intent_values: auto`` (the default)
the front holds every candidate twice, on the trained model's values and on their continuation under the task policy
(fitted once), and the choice names which the fusion reads (2–4 minutes).
"""

from __future__ import annotations

import copy
import json
import math
import os
import time
from dataclasses import asdict

from torchrl_fusion._io import sha256_of
from torchrl_fusion.calibration import (
    FusionCalibration,
    calibrate_fusion,
    choose_by_prediction,
    predicted_front,
)
from torchrl_fusion.pipeline.config import (
    FUSION_SETTINGS,
    PAPER_FUSION,
    CalibrationRules,
    ConfigError,
)
from torchrl_fusion.pipeline.factories import registration
from torchrl_fusion.pipeline.fusion_intent import calibration_inputs, load_fusion_intent
from torchrl_fusion.pipeline.fusion_settings import FusionSettings, intent_window
from torchrl_fusion.pipeline.run import RunDirectory
from torchrl_fusion.pipeline.task_budget import DENSE_REWARDS, budget_floor_of, guarded_by_budget, reward_density

__all__ = [
    "CALIBRATION_FILE",
    "calibrate_run",
    "predicted_choice",
    "prediction_gamma_of",
    "resolve_fusion",
    "resolve_fusion_settings",
]

CALIBRATION_FILE = "calibration.json"


_SELECTION_KEYS = (
    "select",
    "retention_budget",
    "fitted_updates",
    "prediction_gamma",
    "retention_estimator",
    "prediction_fits",
    "prediction_horizon",
    "adherence_estimator",
)


def _rules(config: dict) -> dict:
    """``fusion.calibration`` with the schema's defaults filled in, and the selection it can make: a user's fusion
    operator (a ``_target_``) cannot be replayed along the stored episodes, so ``predicted`` then reads as ``rules``."""
    rules = {**asdict(CalibrationRules()), **config["fusion"]["calibration"]}
    if rules["select"] == "predicted" and not isinstance(config["fusion"]["operator"], str):
        rules["select"] = "rules"
    return rules


def compares_intent_values(config: dict) -> bool:
    """Whether the calibration's front compares the trained model's values with their continuation
    (``fusion.intent_values: auto``): only a predicted selection ranked by the fitted intent value can, since a
    first-order gain is in each source's own units; otherwise ``auto`` reads the trained model's values."""
    rules = _rules(config)
    return (
        config["fusion"]["intent_values"] == "auto"
        and rules["select"] == "predicted"
        and rules["adherence_estimator"] == "fitted"
    )


_LATER_INTENT_KEYS = ("pairs", "noise", "pair_file", "active", "holdout")
"""``intent`` settings a calibration's inputs hold only when set (null in every calibration written before them)."""


def _inputs(config: dict, run) -> dict:
    """What a calibration depends on: the checkpoints it reads and the labelling that picks its episodes."""
    inputs = {}
    for stage in ("task", "intent"):
        path = run.find_checkpoint(stage)
        if path is None:
            raise FileNotFoundError(f"fusion.calibrate needs the {stage!r} checkpoint (run train_{stage} first).")
        inputs[f"{stage}_sha256"] = sha256_of(path)
    inputs["rules"] = _rules(config)
    if inputs["rules"]["select"] == "rules":  # as before the selection existed: earlier calibration.json files hold
        inputs["rules"] = {k: v for k, v in inputs["rules"].items() if k not in _SELECTION_KEYS}
    else:
        inputs["fusion_operator"] = config["fusion"]["operator"]
        # The first-order adherence estimator is left out: predictions made before the fitted one existed (all first
        # order) keep their inputs, and are recomputed under the fitted default.
        if inputs["rules"]["adherence_estimator"] == "first_order":
            del inputs["rules"]["adherence_estimator"]
    # The keys added after the first calibrations only when set: calibrations written before they existed keep their
    # inputs.
    inputs["intent"] = {
        k: v
        for k, v in config["intent"].items()
        if k not in ("updates", "resume", "checkpoint_every") and not (k in _LATER_INTENT_KEYS and v is None)
    }
    values = config["fusion"]["intent_values"]
    if values == "auto" and not compares_intent_values(config):
        values = "rudder"  # nothing compared, nothing chosen: the trained model's values
    if values != "rudder":  # only then: earlier calibrations keep their inputs
        inputs["intent_values"] = values
        inputs["continuation_updates"] = config["fusion"]["continuation_updates"]
    if config["fusion"].get("budget") is not None and _rules(config)["select"] == "predicted":
        inputs["budget"] = config["fusion"]["budget"]  # only then: calibrations without a budget keep their inputs
        if inputs["budget"] == "auto":
            inputs["dense_rewards"] = DENSE_REWARDS
    window = intent_window(config)
    if window is not None:  # only then: calibrations of whole-episode runs keep their inputs
        inputs["intent_window"] = window
    return json.loads(json.dumps(inputs))  # as it reads back from calibration.json


def _read_cached(run, inputs: dict) -> dict | None:
    """A ``calibration.json`` of this run (or an inherited one) computed from the same inputs, else None."""
    for root in (run.path, *run.inherit):
        path = root / CALIBRATION_FILE
        if path.exists():
            try:
                saved = json.loads(path.read_text())
            except (OSError, ValueError):
                continue  # unreadable: recompute (and rewrite it below)
            if not (isinstance(saved, dict) and saved.get("inputs") == inputs):
                continue
            settings = saved.get("settings")
            if not isinstance(settings, dict) or not all(
                isinstance(settings.get(k), (int, float)) and math.isfinite(settings[k]) for k in FUSION_SETTINGS
            ):
                print(f"[calibrate] {path}: its settings are missing or not finite numbers; recomputing.", flush=True)
                continue
            return saved
    return None


def prediction_gamma_of(config: dict) -> float:
    """``fusion.calibration.prediction_gamma``; where it is null, 1 with a ``prediction_horizon`` (the evaluation counts
    undiscounted rewards) and the task's discount without."""
    rules = _rules(config)
    if rules["prediction_gamma"] is not None:
        return float(rules["prediction_gamma"])
    return 1.0 if rules["prediction_horizon"] is not None else float(config["task"]["gamma"])


def predicted_choice(config: dict, episodes, task_module, intent, budget: float, updates: int):
    """``fusion.calibration.select=predicted``: the predicted front of ``config``'s candidates on ``episodes``
    (:func:`~torchrl_fusion.calibration.predicted_front`, the other rule constants from ``fusion.calibration``) and
    the choice at ``budget`` (:func:`~torchrl_fusion.calibration.choose_by_prediction`). With
    ``fusion.intent_values: auto`` the front holds every candidate twice, fused with the trained model's values
    (``intent``) and with their continuation under the task policy, all scored by the trained model's ``r'``.

    Returns:
        ``(front, chosen, within_budget)``.
    """
    operator = config["fusion"]["operator"]
    if not isinstance(operator, str):
        raise ConfigError(
            f"fusion.calibration.select=predicted replays a registered fusion operator by name; "
            f"fusion.operator is {operator!r}."
        )
    rules = {k: v for k, v in _rules(config).items() if k not in _SELECTION_KEYS}
    alternatives = None
    if compares_intent_values(config):  # ``intent`` is then the trained model (calibration_inputs)
        continuation = load_fusion_intent(config, (episodes, task_module, intent), values="task_continuation")
        alternatives = {"rudder": intent, "task_continuation": continuation}
    front = predicted_front(
        episodes,
        task_module,
        intent,
        intent_values=alternatives,
        gamma=prediction_gamma_of(config),
        action_space=registration(config).action_space,
        intent_window=intent_window(config),
        fusion=operator,
        estimator=_rules(config)["retention_estimator"],
        adherence=_rules(config)["adherence_estimator"],
        fitting=_fitting(config, updates),
        **rules,
    )
    chosen, within = choose_by_prediction(front, budget)
    if guarded_by_budget(config, within, reward_density(episodes)):  # retention is then the budget's to keep
        chosen, _ = choose_by_prediction(front, budget, guarded=True)
    return front, chosen, within


def _fitting(config: dict, updates: int) -> dict:
    """The retention estimator's arguments from ``fusion.calibration``."""
    rules = _rules(config)
    if rules["retention_estimator"] == "task_copy":
        return {"updates": updates}
    if rules["retention_estimator"] == "linear":
        return {"fits": rules["prediction_fits"]}
    return {"updates": updates, "fits": rules["prediction_fits"], "horizon": rules["prediction_horizon"]}


def calibrate_run(config: dict) -> dict:
    """The calibration of ``config``'s run: read from ``calibration.json`` when its inputs match, else computed.

    Returns the JSON payload: ``settings`` (the five values), ``measured``, ``rules``, ``inputs``, ``seconds``.

    Raises:
        FileNotFoundError: a checkpoint is missing, or the trajectory storage is missing and no matching
            ``calibration.json`` exists (the message says how to proceed).
    """

    run = RunDirectory(config)
    inputs = _inputs(config, run)
    cached = _read_cached(run, inputs)
    if cached is not None:
        return cached
    if not (run.trajectories / "trajectories.json").exists():
        raise FileNotFoundError(
            f"fusion.calibrate needs the stored trajectories (looked in {run.trajectories}) or a calibration.json computed "
            f"from this run's checkpoints; regenerate the task run's storage, or give every fusion setting "
            f"(fusion.t_task, t_min, t_max, eta, slope) explicitly."
        )
    started = time.perf_counter()
    storage, episodes, task_module, intent = calibration_inputs(config)
    rules = _rules(config)
    selection = {key: rules.pop(key) for key in _SELECTION_KEYS}
    select, budget, updates = selection["select"], selection["retention_budget"], selection["fitted_updates"]
    if select != config["fusion"]["calibration"].get("select", select):
        print(
            "[calibrate] fusion.operator is a user's operator, which the predicted front cannot replay: "
            "the calibration rules' own setting is used (fusion.calibration.select=rules).",
            flush=True,
        )
    common = dict(action_space=registration(config).action_space, intent_window=intent_window(config))
    calibration: FusionCalibration = calibrate_fusion(episodes, task_module, intent, **common, **rules)
    payload = {
        "settings": calibration.fusion_settings(),
        "measured": calibration.measured,
        "rules": calibration.rules,
        "inputs": inputs,
        "storage": {"path": str(run.trajectories), "episodes": len(storage), "steps": storage.num_steps},
    }
    if select == "predicted":
        front, chosen, within = predicted_choice(config, episodes, task_module, intent, budget, updates)
        density = reward_density(episodes)
        guarded = guarded_by_budget(config, within, density)
        payload["settings"] = chosen.settings
        if guarded:  # the task-advantage budget the fusion runs under
            auto = config["fusion"]["budget"] == "auto"
            payload["budget"] = min(float(budget), 1.0) if auto else float(config["fusion"]["budget"])
            # Valued now, while the storage is here: a run published without it still evaluates.
            payload["budget_floor"] = dict(zip(("value", "source"), budget_floor_of(config)))
        if chosen.intent_values is not None:
            payload["intent_values"] = chosen.intent_values
        payload["selection"] = {
            "select": "predicted",
            "retention_budget": budget,
            "prediction_gamma": prediction_gamma_of(config),
            "retention_estimator": selection["retention_estimator"],
            "prediction_horizon": selection["prediction_horizon"],
            "adherence_estimator": selection["adherence_estimator"],
            "within_budget": within,
            "guarded_by_budget": guarded,
            "reward_density": round(density, 4),
            "chosen": front.index(chosen),
            "front": [candidate.to_dict() for candidate in front],
        }
    payload["seconds"] = round(time.perf_counter() - started, 2)
    path = run.path / CALIBRATION_FILE
    tmp = path.with_suffix(f".json.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(payload, indent=2))
    os.replace(tmp, path)
    return payload


def resolve_fusion(config: dict) -> tuple[dict, dict]:
    """``config`` with every null fusion setting filled in, and where each value came from.

    Returns:
        ``(config, sources)``: a copy of ``config`` whose ``fusion`` section holds numbers only (and
        ``fusion.intent_values: auto`` the values the calibration chose, else ``"rudder"``), and
        ``{"settings": {name: "explicit" | "calibrated" | "paper"}, "calibration": payload or None}``.

    Raises:
        ConfigError: the resolved ``t_min`` exceeds ``t_max`` (an explicit one against a calibrated one).
    """
    fusion = config["fusion"]
    missing = [name for name in FUSION_SETTINGS if fusion[name] is None]
    sources = {name: "explicit" for name in FUSION_SETTINGS if name not in missing}
    calibration = None
    values = {}
    if missing and fusion["calibrate"]:
        calibration = calibrate_run(config)
        values = calibration["settings"]
        sources.update({name: "calibrated" for name in missing})
    elif missing:
        values = PAPER_FUSION
        sources.update({name: "paper" for name in missing})
    resolved = copy.deepcopy(config)
    for name in missing:
        resolved["fusion"][name] = float(values[name])
    if fusion["intent_values"] == "auto":  # chosen with the setting; the trained model's where nothing was compared
        resolved["fusion"]["intent_values"] = (calibration or {}).get("intent_values", "rudder")
        if "intent_values" in (calibration or {}):
            sources["intent_values"] = "calibrated"
    settings = resolved["fusion"]
    if "dynamic" in config["evaluate"]["methods"] and settings["t_min"] > settings["t_max"]:
        raise ConfigError(
            f"fusion.t_min = {settings['t_min']:.4g} ({sources['t_min']}) exceeds fusion.t_max = "
            f"{settings['t_max']:.4g} ({sources['t_max']}); give both, or neither."
        )
    if fusion.get("budget") == "auto":  # a budget where the calibration's front chose one (guarded_by_budget)
        resolved["fusion"]["budget"] = (calibration or {}).get("budget")
        if resolved["fusion"]["budget"] is not None:
            sources["budget"] = "calibrated: no candidate predicted within the retention budget"
    if resolved["fusion"].get("budget") is not None:
        cached = (calibration or {}).get("budget_floor")
        if fusion.get("budget_floor") is None and cached is not None:  # valued with the stored episodes
            resolved["fusion"]["budget_floor"], sources["budget_floor"] = float(cached["value"]), cached["source"]
        else:
            resolved["fusion"]["budget_floor"], sources["budget_floor"] = budget_floor_of(config)
    extra = [name for name in ("intent_values", "budget", "budget_floor") if name in sources]
    names = (*FUSION_SETTINGS, *extra)
    return resolved, {"settings": {name: sources[name] for name in names}, "calibration": calibration}


def resolve_fusion_settings(config: dict) -> FusionSettings:
    """:func:`resolve_fusion` as the actors and env transforms take it: a
    :class:`~torchrl_fusion.pipeline.fusion_settings.FusionSettings` with each setting's source.

    Examples:
        >>> from torchrl_fusion.pipeline import load_config
        >>> resolve_fusion_settings(load_config("quickstart", ["fusion.calibrate=false"])).sources["t_max"]
        'paper'
    """
    resolved, sources = resolve_fusion(config)
    return FusionSettings.from_config(resolved, sources["settings"])
