"""Recipe `fusion_front`: the predicted trade-off of candidate fusion settings, from a run's stored data alone.

Usage: python recipes/fusion_front.py CONFIG [--budget 0.95] [--updates 3000] [--png FRONT.png] [--json FRONT.json]
                                        [--set SECTION.KEY=VALUE ...]

CONFIG is a run's YAML (e.g. ``results/grid_table2/preference.yaml``); its task and intent checkpoints and its
trajectory storage are read, no environment is stepped and nothing is written into the run (but, with
``fusion.intent_values`` ``task_continuation`` or ``auto``, the continuation values' checkpoint, fitted once; with
``auto`` every candidate is listed twice, fused with the trained model's values and with their continuation). Every candidate
(:data:`torchrl_fusion.calibration.CANDIDATE_QUANTILES`: the calibration rules at other quantiles) gets its predicted
intent gain (first order), its fitted intent value (``fusion.calibration.adherence_estimator=fitted``, the default: the
intent reward r' valued following it) and task retention (fitted Q evaluation,
``fusion.calibration.retention_estimator``: by default every candidate and the task's greedy policy in one joint fit,
3 fits each; with a 95 % bootstrap interval over the stored episodes and the fits); the one
``fusion.calibration.select=predicted`` would choose at ``--budget`` is marked. This is what to
look at before running anything: if no candidate keeps the budget, or the chosen one gains little over the rules'
own (``intent_decides 0.5, task_decides 0.75``) or is not predicted to gain over the DQN at all (said below the
table), set the temperatures by hand or label more episodes.
"""

import argparse
import json
import time
from pathlib import Path

from torchrl_fusion.pipeline import load_config
from torchrl_fusion.pipeline.calibration import predicted_choice, prediction_gamma_of
from torchrl_fusion.pipeline.cli import recipe_main
from torchrl_fusion.pipeline.fusion_intent import calibration_inputs
from torchrl_fusion.pipeline.task_budget import guarded_by_budget, reward_density


def _plot(front, chosen, budget: float, title: str, path: Path, fitted: bool) -> None:
    """Retention against what the selection maximises (:attr:`CandidatePrediction.adherence`)."""
    from matplotlib.figure import Figure  # no pyplot: no backend or global figure state

    figure = Figure(figsize=(6, 4.2))
    axis = figure.subplots()
    for candidate in front:
        low, high = candidate.retention_interval
        marker = "*" if candidate is chosen else "o"
        axis.errorbar(
            candidate.adherence,
            candidate.retention,
            yerr=[[candidate.retention - low], [high - candidate.retention]],
            fmt=marker,
            markersize=14 if candidate is chosen else 6,
            color="C3" if candidate is chosen else "C0",
            capsize=3,
        )
        q = candidate.quantiles
        axis.annotate(
            f"{q['intent_decides']:g}/{q['task_decides']:g}"
            + ("" if candidate.intent_values in (None, "rudder") else " (continuation)"),
            (candidate.adherence, candidate.retention),
            textcoords="offset points",
            xytext=(5, 4),
            fontsize=7,
        )
    axis.axhline(budget, color="grey", linestyle="--", linewidth=1, label=f"retention budget {budget:g}")
    axis.set_xlabel(
        "predicted intent value (r' following the setting, fitted Q)"
        if fitted
        else "predicted intent gain (first order, Q')"
    )
    axis.set_ylabel("predicted task retention (fitted Q evaluation)")
    axis.set_title(title, fontsize=9)
    axis.legend(fontsize=8, loc="lower left")
    figure.tight_layout()
    figure.savefig(path, dpi=120)


def main() -> None:
    parser = argparse.ArgumentParser(prog="recipes/fusion_front.py", description=__doc__.splitlines()[0])
    parser.add_argument("config", type=Path, help="a run's YAML config (its checkpoints and storage are read)")
    parser.add_argument("--budget", type=float, help="the retention budget (default: fusion.calibration's, 0.95)")
    parser.add_argument("--updates", type=int, help="fitted Q updates (default: fusion.calibration.fitted_updates)")
    parser.add_argument("--png", type=Path, help="plot the front here")
    parser.add_argument("--json", type=Path, help="write the front here")
    parser.add_argument("--set", nargs="*", default=[], metavar="SECTION.KEY=VALUE", help="config overrides")
    args = parser.parse_args()
    config = load_config(args.config, args.set)
    rules = config["fusion"]["calibration"]
    budget = args.budget if args.budget is not None else rules["retention_budget"]
    updates = args.updates if args.updates is not None else rules["fitted_updates"]
    started = time.perf_counter()
    _, episodes, task_module, intent = calibration_inputs(config)
    front, chosen, within = predicted_choice(config, episodes, task_module, intent, budget, updates)
    seconds = time.perf_counter() - started
    horizon = rules["prediction_horizon"]
    print(
        f"\n{args.config}: {episodes.shape[0]} stored episodes, {len(front)} candidates, {seconds:.1f} s "
        f"(no environment step); retention by the {rules['retention_estimator']} estimator, "
        + (f"within {horizon} steps, " if horizon else "")
        + f"discounted at γ = {prediction_gamma_of(config):g}\n"
    )
    fitted = rules["adherence_estimator"] == "fitted"
    sources = front[0].intent_values is not None  # fusion.intent_values=auto: the values each candidate fuses
    print(
        ("| intent values " if sources else "")
        + "| intent_decides | task_decides | T_φ | T_min | T_max | m | predicted intent gain | "
        + ("fitted intent value [95 % bootstrap] | " if fitted else "")
        + "overturned | predicted retention [95 % bootstrap] | |"
    )
    print(("|---" if sources else "") + "|---|---|---|---|---|---|---|---|---|---|" + ("---|" if fitted else ""))
    for candidate in front:
        s, q = candidate.settings, candidate.quantiles
        low, high = candidate.retention_interval
        mark = "**chosen**" if candidate is chosen else ""
        value = ""
        if fitted:
            v_low, v_high = candidate.intent_value_interval
            value = f"{candidate.intent_value:.4g} [{v_low:.4g}, {v_high:.4g}] | "
        print(
            (f"| {candidate.intent_values} " if sources else "")
            + f"| {q['intent_decides']:g} | {q['task_decides']:g} | {s['t_task']:.4g} | {s['t_min']:.4g} | "
            f"{s['t_max']:.4g} | {s['slope']:.4g} | {candidate.intent_gain:.4g} | {value}{candidate.overturned:.3f} | "
            f"{candidate.retention:.3f} [{low:.3f}, {high:.3f}] | {mark} |"
        )
    if guarded_by_budget(config, within, reward_density(episodes)):
        how = (
            "no candidate keeps it with confidence (its interval's lower end), so"
            if not within
            else f"fusion.budget={config['fusion']['budget']}:"
        )
        outcome = (
            f"{how} the fusion runs under a task-advantage budget that keeps it at run time, and the most "
            "wish-following candidate is chosen."
        )
    elif within:
        outcome = "the most wish-following candidate that keeps it is chosen."
    else:
        outcome = (
            "no candidate keeps it with confidence (its interval's lower end); the one giving the intent the least say "
            "(the rules' own) is chosen."
        )
    print(f"\nbudget {budget:g}: {outcome}")
    if fitted and chosen.intent_value_interval[1] <= 0:
        low, high = chosen.intent_value_interval
        print(
            f"the chosen candidate is not predicted to follow the wish more than the DQN (fitted intent value "
            f"{chosen.intent_value:.4g} [{low:.4g}, {high:.4g}] ≤ 0): expect no gain from it; relax the budget, set the "
            "temperatures by hand, or label more episodes."
        )
    if args.png:
        _plot(front, chosen, budget, f"{args.config} ({episodes.shape[0]} stored episodes)", args.png, fitted)
        print(f"front plotted to {args.png}")
    if args.json:
        payload = {
            "budget": budget,
            "within_budget": within,
            "chosen": front.index(chosen),
            "seconds": round(seconds, 1),
            "retention_estimator": rules["retention_estimator"],
            "adherence_estimator": rules["adherence_estimator"],
            "prediction_horizon": horizon,
            "prediction_gamma": prediction_gamma_of(config),
            "front": [c.to_dict() for c in front],
        }
        args.json.write_text(json.dumps(payload, indent=2))


if __name__ == "__main__":
    recipe_main(main)
