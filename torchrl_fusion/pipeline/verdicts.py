"""Verdicts: retention, the gap closed, and whether dynamic fusion meets a target, each with its 95 % interval over
seeds (:func:`~torchrl_fusion.evaluation.statistics.interval`).

One implementation used by every evaluation's printed verdict (:func:`verdict_block`), the quickstart, the
reproduction's tables (:func:`target_verdict`, :func:`row_measures`) and ``recipes/tune_fusion.py``.
"""

from __future__ import annotations

from torchrl_fusion.evaluation.retention import retention
from torchrl_fusion.evaluation.statistics import interval
from torchrl_fusion.pipeline.reporting import metric_directions
from torchrl_fusion.pipeline.wishes import wish_name, wish_targets

__all__ = [
    "adherence_difference",
    "pattern_check",
    "retention",
    "retention_per_seed",
    "row_measures",
    "target_verdict",
    "verdict",
    "verdict_block",
]


def retention_per_seed(dynamic_rows: list[dict], dqn_rows: list[dict], floor: float | None = None) -> list[float]:
    """:func:`retention` of ``score`` per seed (paired rows), leaving out the seeds where it is undefined."""
    if not dynamic_rows or "score" not in dynamic_rows[0]:  # a registration without a "score" metric: no retention
        return []
    values = [retention(d["score"], q["score"], floor) for d, q in zip(dynamic_rows, dqn_rows)]
    return [value for value in values if value is not None]


def _retention_text(target: dict) -> str:
    floor = target.get("score_floor")
    return "return kept relative to DQN's" if floor is None else f"share of DQN's return above {floor:g}"


def _unfloored_text(per_seed: dict) -> str:
    mean, low, high = _interval(retention_per_seed(per_seed["dynamic"], per_seed["dqn"]))
    return f" (without the floor, the return kept relative to DQN's: {mean:.3f} [{low:.3f}, {high:.3f}])"


def _floor_text(target: dict) -> str:
    floor = target.get("score_floor")
    return "" if floor is None else f"; above a floor of {floor:g}"


def verdict(low: float, high: float, target: float) -> str:
    """``met`` when the interval's lower end clears the target, ``missed`` when its upper end does not, else ``open``."""
    if low == low and low >= target:
        return "met"
    if high == high and high < target:
        return "missed"
    return "open"


def target_verdict(config: dict, evaluated: dict, default: bool = False) -> dict | None:
    """This project's target for the ``dynamic`` row (the wish's stated target,
    :func:`~torchrl_fusion.pipeline.wishes.wish_targets`; with ``default``, :data:`~torchrl_fusion.pipeline.wishes.DEFAULT_TARGETS` where none is
    stated), judged on the
    run's per-seed sample (:func:`row_measures`: the methods share their seeds, so each measure is paired per seed).

    A part's verdict is ``met`` when its 95 % interval over seeds clears the target, ``missed`` when the interval lies
    below it, ``open`` otherwise; the row is ``missed`` if a part is, else ``open`` if a part is, else ``met``. A row
    evaluated without an adherence baseline (DQN and dynamic only) has no gap to measure: its adherence part is
    ``missed`` when the interval of dynamic's gain over DQN does not reach above 0, else ``open``.

    Returns ``None`` when the wish has no target or the run no DQN and dynamic per-seed values; else a dict with
    ``"score"`` and ``"adherence"`` (readable parts, each ending in its verdict), ``"verdict"`` and ``"seeds"``.
    A baseline that adheres *less* than DQN (RUDDER crashing early visits the wished lane less) leaves the gap
    undefined: that part is judged like a row without a baseline, so it is never ``met``. Only when DQN ties the best
    baseline on every seed is there no gap to close; the part is then ``missed`` only if dynamic clearly adheres less.
    """
    target = wish_targets(config, default=default)
    per_seed = evaluated.get("per_seed", {})
    if target is None or "dynamic" not in per_seed or "dqn" not in per_seed:
        return None
    measures = row_measures(config, evaluated, target)
    verdicts = []
    mean, low, high = measures["retention"]
    if "score_at_least" in target:
        score = _interval([d["score"] for d in per_seed["dynamic"]])
        verdicts.append(_verdict(score[1], score[2], target["score_at_least"]))
        score_part = (
            f"score {score[0]:.3f} [{score[1]:.3f}, {score[2]:.3f}] (target ≥ {target['score_at_least']}; "
            f"retention {mean:.3f}) — {verdicts[-1]}"
        )
    else:
        verdicts.append(_verdict(low, high, target["score_ratio"]))
        score_part = (
            f"retention {mean:.3f} [{low:.3f}, {high:.3f}] (target ≥ {target['score_ratio']}"
            f"{_floor_text(target)}) — {verdicts[-1]}"
        )
    adherence = []
    for metric, measure in measures.items():
        if not isinstance(measure, dict):
            continue
        if measure["value"] is None:  # DQN ties the best baseline on every seed: nothing to close, nothing to lose
            m, lo, hi = measure["gain"]
            if hi < 0:
                verdicts.append("missed")
                adherence.append(
                    f"{metric}: no gap to close (DQN adheres as well as {measure['best']}), but dynamic adheres less "
                    f"than DQN by {-m:.3f} [{-hi:.3f}, {-lo:.3f}] — missed"
                )
            else:
                adherence.append(f"{metric}: no gap to close (DQN adheres as well as {measure['best']})")
            continue
        m, lo, hi = measure["value"]
        if measure["kind"] == "gain":
            verdicts.append("missed" if hi == hi and hi <= 0 else "open")
            adherence.append(
                f"{metric} gain over DQN {m:+.3f} [{lo:+.3f}, {hi:+.3f}] ({measure['why']}) — {verdicts[-1]}"
            )
            continue
        verdicts.append(_verdict(lo, hi, measure["target"]))
        what = (
            f"{metric} {m:.3f}"
            if measure["kind"] == "at_least"
            else f"{metric} gap closed vs {measure['best']} {m:.3f}"
        )
        adherence.append(f"{what} [{lo:.3f}, {hi:.3f}] (target ≥ {measure['target']}) — {verdicts[-1]}")
    verdict = "missed" if "missed" in verdicts else ("open" if "open" in verdicts else "met")
    return {"score": score_part, "adherence": adherence, "verdict": verdict, "seeds": measures["seeds"]}


def row_measures(config: dict, evaluated: dict, target: dict | None = None) -> dict:
    """Retention (:func:`retention`, per seed) and, per adherence column of ``target`` (default: the wish's stated
    target, :func:`~torchrl_fusion.pipeline.wishes.wish_targets`), the share of the DQN → best baseline gap that
    dynamic closes — each per seed (paired: the same seeds) with a 95 % interval over seeds. A column the evaluation
    did not record is left out."""
    per_seed = evaluated["per_seed"]
    results = evaluated["results"]
    directions = metric_directions(config)
    n = len(per_seed["dynamic"])
    out = {"seeds": n}
    target = wish_targets(config, default=False) or {} if target is None else target
    out["retention"] = _interval(retention_per_seed(per_seed["dynamic"], per_seed["dqn"], target.get("score_floor")))
    baselines = [m for m in results if m not in ("dqn", "dynamic") and m in per_seed]
    for metric, rule in target.get("adherence", {}).items():
        if metric not in per_seed["dynamic"][0] or metric not in directions:
            continue
        if "at_least" in rule:
            out[metric] = {
                "kind": "at_least",
                "target": rule["at_least"],
                "value": _interval([d[metric] for d in per_seed["dynamic"]]),
            }
            continue
        sign = 1 if directions[metric] else -1
        gains = [sign * (d[metric] - q[metric]) for d, q in zip(per_seed["dynamic"], per_seed["dqn"])]
        if not baselines:  # no baseline evaluated (the conflict rows): the gain over DQN alone
            out[metric] = {
                "kind": "gain",
                "target": rule["gap"],
                "value": _interval(gains),
                "why": "no baseline evaluated",
            }
            continue
        best = max(baselines, key=lambda m: sign * results[m][metric]["mean"])
        pairs = list(zip(per_seed["dynamic"], per_seed["dqn"], per_seed[best]))
        gaps = [
            (d[metric] - q[metric]) / (b[metric] - q[metric]) for d, q, b in pairs if sign * (b[metric] - q[metric]) > 0
        ]
        if gaps:
            out[metric] = {"kind": "gap", "target": rule["gap"], "best": best, "value": _interval(gaps)}
        elif all(b[metric] == q[metric] for _, q, b in pairs):  # DQN already adheres as well as the best baseline
            out[metric] = {"kind": "gap", "target": rule["gap"], "best": best, "value": None, "gain": _interval(gains)}
        else:
            # Every baseline adheres *less* than DQN (Highway binary: RUDDER crashes early, so it visits lane 2 less):
            # the gap is undefined, not closed, so only the gain over DQN is measured — never a "met".
            out[metric] = {
                "kind": "gain",
                "target": rule["gap"],
                "value": _interval(gains),
                "why": f"{best} adheres less than DQN: gap undefined",
            }
    return out


def adherence_difference(config: dict, reference: dict, candidate: dict) -> dict[str, tuple[float, float, float]]:
    """How much more ``candidate``'s dynamic row follows the wish than ``reference``'s (two evaluations of the same
    checkpoints and seeds under other fusion settings: calibrated against hand-tuned), per adherence column of the
    wish's target: the per-seed difference in the wish's direction (positive: ``candidate`` adheres more), mean and
    95 % interval over the seeds both evaluated. A column either did not record is left out.
    """
    target = wish_targets(config, default=False) or {}
    directions = metric_directions(config)
    seeds = [s for s in candidate.get("seeds", []) if s in set(reference.get("seeds", []))]
    by_seed = {
        name: dict(zip(evaluated.get("seeds", []), evaluated["per_seed"]["dynamic"]))
        for name, evaluated in (("reference", reference), ("candidate", candidate))
    }
    out = {}
    for metric in target.get("adherence", {}):
        rows = [(by_seed["reference"][s], by_seed["candidate"][s]) for s in seeds]
        if metric not in directions or not rows or not all(metric in r and metric in c for r, c in rows):
            continue
        sign = 1 if directions[metric] else -1
        out[metric] = interval([sign * (c[metric] - r[metric]) for r, c in rows])
    return out


def pattern_check(config: dict, evaluated: dict) -> list[str]:
    """The paper's pattern, judged on this run alone so that a reader on any machine can judge its table: dynamic
    fusion keeps the task (:func:`retention` ≥ 0.95) and follows the wish more than the DQN (a per-seed gain over DQN
    > 0 on each of the wish's adherence columns: the stated target's, else ``wish_score``), each with its 95 % interval
    over seeds and a verdict (``met`` when the interval clears the bar, ``missed`` when it lies below, ``open``
    otherwise — three seeds decide little)."""
    per_seed = evaluated.get("per_seed", {})
    if "dynamic" not in per_seed or "dqn" not in per_seed:
        return []
    target = wish_targets(config)
    directions = metric_directions(config)
    lines = []
    if "score" in per_seed["dynamic"][0]:
        floor = target.get("score_floor")
        mean, low, high = _interval(retention_per_seed(per_seed["dynamic"], per_seed["dqn"], floor))
        # A floor far below what a failed episode returns makes any policy look kept (a floor of −10,000 on
        # CliffWalking: 0.991 for a policy that never reaches the goal): show the floor-free figure beside it.
        unfloored = "" if floor is None else _unfloored_text(per_seed)
        lines.append(
            f"dynamic keeps the task: retention ({_retention_text(target)}) {mean:.3f} [{low:.3f}, {high:.3f}], "
            f"bar ≥ 0.95 — {_verdict(low, high, 0.95)}{unfloored}"
        )
    for metric in target["adherence"]:
        if metric not in per_seed["dynamic"][0] or metric not in directions:
            continue
        sign = 1 if directions[metric] else -1
        gains = [sign * (d[metric] - q[metric]) for d, q in zip(per_seed["dynamic"], per_seed["dqn"])]
        mean, low, high = _interval(gains)
        better = "more" if sign > 0 else "fewer"
        lines.append(
            f"dynamic follows the wish: {metric.replace('_', ' ')} {better} than DQN by {mean:.3f} "
            f"[{low:.3f}, {high:.3f}], bar > 0 — {_verdict(low, high, 1e-12)}"
        )
    return [f"{line} ({len(per_seed['dynamic'])} seeds)" for line in lines]


def verdict_block(config: dict, evaluated: dict) -> list[str]:
    """What every evaluation prints below its table: each method's ``score`` with its 95 % interval over seeds, the
    paper's pattern (:func:`pattern_check`) and this project's target for the wish (:func:`target_verdict`, with
    :data:`~torchrl_fusion.pipeline.wishes.DEFAULT_TARGETS` where the wish states none)."""
    per_seed = evaluated.get("per_seed", {})
    lines = []
    for method, rows in per_seed.items():
        if rows and "score" in rows[0]:
            mean, low, high = _interval([row["score"] for row in rows])
            lines.append(f"{method} score {mean:.3f} [{low:.3f}, {high:.3f}] ({len(rows)} seeds)")
    lines += pattern_check(config, evaluated)
    check = target_verdict(config, evaluated, default=True)
    if check is not None:
        parts = "; ".join([check["score"], *check["adherence"]])
        lines.append(f"target for the wish ({wish_name(config)}): {check['verdict']} — {parts}")
    selection = (evaluated.get("calibration") or {}).get("selection")
    if selection is not None and "dynamic" in per_seed and "dqn" in per_seed:
        chosen = selection["chosen"]
        low, high = chosen["retention_interval"]
        mean, m_low, m_high = _interval(retention_per_seed(per_seed["dynamic"], per_seed["dqn"]))
        guarded = selection.get("guarded_by_budget")
        how = (
            "the most wish-following candidate: the task-advantage budget keeps its retention"
            if guarded
            else (f"budget {selection['retention_budget']:g}")
        )
        lines.append(
            f"predicted before running (fusion.calibration.select=predicted, {how}): retention "
            f"{chosen['retention']:.3f} [{low:.3f}, {high:.3f}] (fitted Q{' without the budget' if guarded else ''}, "
            f"bootstrap over stored episodes); measured {mean:.3f} [{m_low:.3f}, {m_high:.3f}]"
        )
    return lines


_interval = interval  # the names the module's own code reads
_verdict = verdict
