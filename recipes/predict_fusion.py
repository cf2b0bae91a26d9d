"""Predicted against measured: a fusion setting's task cost and intent gain from stored episodes alone
(:func:`torchrl_fusion.calibration.predict_greedy_fusion`), beside what each evaluated run of a results folder measured,
and the rank correlation across the runs (Spearman's ρ) — how well the prediction orders settings.

Usage (from the repository root):
    python recipes/predict_fusion.py results/grid_sensitivity [--retention fitted|least_squares|joint|linear]
                                     [--horizon H] [--fits M] [--out results/prediction/grid_sensitivity.md]

``--retention`` adds the predicted retention: ``fitted`` and ``least_squares``
(:func:`torchrl_fusion.calibration.predict_retention`: the fused and the task's greedy policy each evaluated on the
stored transitions, by fitted Q evaluation from a copy of the task network — about 45 s per setting on the grid on a
2-core CPU — or least squares on its features — about 4 s), discounted by the task's γ; or ``joint``
(:func:`torchrl_fusion.calibration.fitted_policy_values`: every setting of a set of checkpoints and the task's greedy
policy in one fit, ``M`` fits each, the undiscounted return within ``H`` steps — by default the stored episodes'
padded length); or ``linear`` (:func:`torchrl_fusion.calibration.linear_policy_values`: the same policies in closed
form, LSTD-Q on ``M`` draws of random features, discounted by ``--gamma`` or the task's γ).

Each run's stored episodes are the intent stage's own draw (as the calibration reads them); a run whose trajectory
storage is not on disk (the pixel grid's) is skipped with a note. Nothing steps an environment.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch
import yaml

from torchrl_fusion.calibration import (
    PolicyValueEstimate,
    fitted_policy_values,
    greedy_probabilities,
    linear_policy_values,
    predict_greedy_fusion,
    predict_retention,
    replay_fused_log_prob,
    stored_action_values,
)
from torchrl_fusion.evaluation.statistics import rank_correlation
from torchrl_fusion.modules.actions import action_to_index
from torchrl_fusion.pipeline.cli import recipe_main
from torchrl_fusion.pipeline.factories import registration
from torchrl_fusion.pipeline.fusion_settings import intent_window
from torchrl_fusion.pipeline.intent import label_episodes, load_intent_model
from torchrl_fusion.pipeline.reporting import metric_directions, wish_label
from torchrl_fusion.pipeline.run import RunDirectory
from torchrl_fusion.pipeline.task import load_task_actor
from torchrl_fusion.pipeline.wishes import wish_name, wish_targets


@torch.no_grad()
def _stored_values(config: dict):
    """``Q``, ``Q'``, legal and valid masks and the stored actions along the intent stage's draw of the run, the
    episodes and the task's Q-network module."""
    storage = RunDirectory(config).open_trajectories()
    episodes = label_episodes(config, storage, torch.Generator().manual_seed(config["intent"]["seed"]))
    task, intent = load_task_actor(config), load_intent_model(config)
    q, qi, legal, valid = stored_action_values(episodes, task.module[0], intent, window=intent_window(config))
    actions = action_to_index(
        episodes.get("action"), registration(config).action_space, episodes.shape, q.shape[-1], "action"
    )
    return (q, qi, legal, valid, actions), episodes, task.module[0]


def _predicted_retention(
    stored, settings: dict, fusion: str, gamma: float, method: str, cache: dict
) -> tuple[float, float, float]:
    """The greedy fused policy's predicted retention and its 95 % bootstrap interval over the stored episodes; the
    reference (the task's greedy policy) is evaluated once per set of checkpoints, kept in ``cache``."""
    (q, qi, legal, valid, actions), episodes, task = stored
    legal = legal | ~valid.unsqueeze(-1)
    log_prob, _ = replay_fused_log_prob(q.double(), qi.double(), legal, valid, actions, **settings, fusion=fusion)
    estimate = predict_retention(
        episodes,
        task,
        log_prob.float(),
        q,
        legal,
        actions,
        valid,
        gamma=gamma,
        reference=cache.get("reference"),
        method=method,
    )
    cache["reference"] = estimate.reference
    return (estimate.retention(), *estimate.retention_interval())


def _joint_retentions(
    stored,
    log_probs: list,
    horizon: int | None,
    fits: int,
    gamma: float | None,
    share_policies: bool = False,
    linear: bool = False,
) -> list[tuple[float, float, float]]:
    """Every setting's predicted retention (and interval) on one set of checkpoints, from one joint fit: the return
    within ``horizon`` steps, or (``gamma`` given, no ``horizon``) the discounted return; ``linear``: in closed form,
    discounted by ``gamma``."""
    (q, _, legal, valid, actions), episodes, task = stored
    legal = legal | ~valid.unsqueeze(-1)
    policies = torch.stack([greedy_probabilities(lp, legal) for lp in log_probs] + [greedy_probabilities(q, legal)])
    if linear:
        keys = list(task.in_keys)
        values = linear_policy_values(episodes, policies, actions, valid, observation_keys=keys, gamma=gamma, fits=fits)
        estimates = [PolicyValueEstimate(candidate=v, reference=values[-1]) for v in values[:-1]]
        return [(e.retention(), *e.retention_interval()) for e in estimates]
    values = fitted_policy_values(
        episodes,
        policies,
        actions,
        valid,
        observation_keys=list(task.in_keys),
        horizon=horizon if horizon is not None or gamma is not None else episodes.shape[1],
        gamma=gamma if gamma is not None else 1.0,
        fits=fits,
        share_policies=share_policies,
    )
    estimates = [PolicyValueEstimate(candidate=v, reference=values[-1]) for v in values[:-1]]
    return [(e.retention(), *e.retention_interval()) for e in estimates]


def _group_lines(rows: list[tuple]) -> list[str]:
    """The table and the rank correlations of settings evaluated on one set of checkpoints (one wish)."""
    config = rows[0][4]
    method = rows[0][6][3] if rows[0][6] is not None else None
    directions = metric_directions(config)
    # The wish's columns: those its target names, and the registration's metrics tied to it.
    targeted = list((wish_targets(config, default=False) or {}).get("adherence", {}))
    tied = [m.name for m in registration(config).metrics if m.wishes and wish_name(config) in m.wishes]
    adherence = [m for m in dict.fromkeys([*targeted, *tied]) if m in rows[0][3]]
    columns = ["score", *adherence]
    lines = [
        f"{wish_label(config)} ({len(rows)} settings on the same checkpoints)",
        "",
        "| run | T_φ | T_min | T_max | η | m | predicted task cost | predicted intent gain | overturned | "
        + (f"predicted retention ({method}) | " if method else "")
        + " | ".join(f"measured {c}" for c in columns)
        + " |",
        "|---" * (9 + bool(method) + len(columns)) + "|",
    ]
    for name, s, p, measured, _, _, kept in rows:
        lines.append(
            f"| {name} | {s['t_task']:.4g} | {s['t_min']:.4g} | {s['t_max']:.4g} | {s['eta']:.4g} | {s['slope']:.4g} | "
            f"{p.task_cost:.4g} | {p.intent_gain:.4g} | {p.overturned:.3f} | "
            + (f"{kept[0]:.3f} [{kept[1]:.3f}, {kept[2]:.3f}] | " if method else "")
            + " | ".join(f"{measured[c]:.3f}" for c in columns)
            + " |"
        )
    cost = [-row[2].task_cost for row in rows]
    lines += [
        "",
        f"- Spearman's ρ, −predicted task cost against measured score: "
        f"{rank_correlation(cost, [row[3]['score'] for row in rows]):.3f}",
    ]
    if method:
        predicted, measured = [row[6][0] for row in rows], [row[3]["score"] for row in rows]
        lines.append(
            f"- Spearman's ρ, predicted retention ({method}) against measured score: "
            f"{rank_correlation(predicted, measured):.3f}"
        )
        if set(measured) <= {0.0, 1.0} and len(set(measured)) == 2:  # a pass/fail score: how well it separates them
            passed = [p for p, m in zip(predicted, measured) if m == 1.0]
            failed = [p for p, m in zip(predicted, measured) if m == 0.0]
            pairs = [(a > b) + 0.5 * (a == b) for a in passed for b in failed]
            lines.append(
                f"- the score is pass/fail here: AUC of the predicted retention, succeeding over failing settings, "
                f"{sum(pairs) / len(pairs):.3f} (succeeding {min(passed):.3f}–{max(passed):.3f}, failing "
                f"{min(failed):.3f}–{max(failed):.3f})"
            )
    for metric in adherence:
        sign = 1.0 if directions.get(metric, True) else -1.0
        measured = [sign * row[3][metric] for row in rows]
        lines.append(
            f"- Spearman's ρ, predicted intent gain against measured {metric} ({'↑' if sign > 0 else '↓, negated'}): "
            f"{rank_correlation([row[2].intent_gain for row in rows], measured):.3f}"
        )
    return [*lines, ""]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("folder", help="a results folder whose runs were evaluated (e.g. results/grid_sensitivity)")
    parser.add_argument(
        "--retention", choices=["fitted", "least_squares", "joint", "linear"], help="add the predicted retention"
    )
    parser.add_argument(
        "--gamma", type=float, help="the retention's discount (default: the task's γ; joint: 1, or discounted if given)"
    )
    parser.add_argument("--horizon", type=int, help="joint: the steps counted (default: the stored episodes' length)")
    parser.add_argument("--fits", type=int, default=3, help="joint: independent fits per setting (default 3)")
    parser.add_argument(
        "--share-policies",
        action="store_true",
        help="joint: one network per fit with a head per setting (as the calibration's front fits them)",
    )
    parser.add_argument("--out", help="also write the tables here (markdown)")
    args = parser.parse_args()
    runs = sorted(p.parent.parent for p in Path(args.folder).glob("*/evaluation/results.json"))
    cache, references, rows, skipped = {}, {}, [], []
    for run in runs:
        evaluated = json.loads((run / "evaluation" / "results.json").read_text())
        if "dynamic" not in evaluated.get("per_seed", {}):
            continue
        config = yaml.safe_load((run / "config_evaluate.yaml").read_text())
        key = json.dumps(evaluated.get("checkpoints"), sort_keys=True)
        if key not in cache:
            try:
                cache[key] = _stored_values(config)
            except FileNotFoundError as err:
                skipped.append(f"{run.name}: {err}")
                continue
        fusion = evaluated["fusion"]
        settings = {name: fusion[name] for name in ("t_task", "t_min", "t_max", "eta", "slope")}
        operator = fusion.get("operator", "geometric")
        prediction = predict_greedy_fusion(*cache[key][0], **settings, fusion=operator)
        kept = None
        if args.retention in ("joint", "linear"):  # fitted below, all settings of these checkpoints at once
            (q, qi, legal, valid, actions), _, _ = cache[key]
            legal_all = legal | ~valid.unsqueeze(-1)
            kept = replay_fused_log_prob(
                q.double(), qi.double(), legal_all, valid, actions, **settings, fusion=operator
            )[0].float()
        elif args.retention:
            kept = (
                *_predicted_retention(
                    cache[key],
                    settings,
                    operator,
                    args.gamma or config["task"]["gamma"],
                    args.retention,
                    references.setdefault(key, {}),
                ),
                args.retention,
            )
            print(f"{run.name}: predicted retention {kept[0]:.3f} [{kept[1]:.3f}, {kept[2]:.3f}]", flush=True)
        per_seed = evaluated["per_seed"]["dynamic"]
        measured = {name: sum(row[name] for row in per_seed) / len(per_seed) for name in per_seed[0]}
        rows.append((run.name, settings, prediction, measured, config, key, kept))
    if not rows:
        raise SystemExit(f"error: no evaluated run with a dynamic row and its stored episodes under {args.folder}.")
    if args.retention in ("joint", "linear"):
        for key in dict.fromkeys(row[5] for row in rows):
            group = [i for i, row in enumerate(rows) if row[5] == key]
            log_probs = [rows[i][6] for i in group]  # each setting's replayed fused policy
            gamma = args.gamma
            if args.retention == "linear" and gamma is None:
                gamma = float(rows[group[0]][4]["task"]["gamma"])
            fitted = _joint_retentions(
                cache[key], log_probs, args.horizon, args.fits, gamma, args.share_policies, args.retention == "linear"
            )
            for i, kept in zip(group, fitted):
                rows[i] = (*rows[i][:6], (*kept, args.retention))
                print(f"{rows[i][0]}: predicted retention {kept[0]:.3f} [{kept[1]:.3f}, {kept[2]:.3f}]", flush=True)
    lines = []
    for key in dict.fromkeys(row[5] for row in rows):  # settings compare only on the same checkpoints (one wish)
        lines += _group_lines([row for row in rows if row[5] == key])
    lines += [f"skipped {line}" for line in skipped]
    text = "\n".join(lines)
    print(text)
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(
            f"`python recipes/predict_fusion.py {args.folder}{f' --retention {args.retention}' if args.retention else ''}"
            f"{f' --gamma {args.gamma:g}' if args.gamma else ''}{f' --horizon {args.horizon}' if args.horizon else ''}"
            f"{f' --fits {args.fits}' if args.retention == 'joint' else ''}` "
            "(stored episodes only; measured: the runs' dynamic rows)\n\n" + text
        )


if __name__ == "__main__":
    recipe_main(main)
