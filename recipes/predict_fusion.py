"""Predicted against measured: a fusion setting's task cost and intent gain from stored episodes alone
(:func:`torchrl_fusion.calibration.predict_greedy_fusion`), beside what each evaluated run of a results folder measured,
and the rank correlation across the runs (Spearman's ρ) — how well the prediction orders settings.

Usage (from the repository root):
    python recipes/predict_fusion.py results/grid_sensitivity [--out results/prediction/grid_sensitivity.md]

Each run's stored episodes are the intent stage's own draw (as the calibration reads them); a run whose trajectory
storage is not on disk (the pixel grid's) is skipped with a note. Nothing steps an environment.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch
import yaml

from torchrl_fusion.calibration import predict_greedy_fusion, stored_action_values
from torchrl_fusion.modules.actions import action_to_index
from torchrl_fusion.pipeline.evaluation import metric_directions, wish_label
from torchrl_fusion.pipeline.factories import intent_window, registration, wish_name, wish_targets
from torchrl_fusion.pipeline.intent import label_episodes, load_intent_model
from torchrl_fusion.pipeline.run import RunDirectory
from torchrl_fusion.pipeline.task import load_task_actor
from torchrl_fusion.pipeline.verdicts import rank_correlation


@torch.no_grad()
def _stored_values(config: dict):
    """``Q``, ``Q'``, legal and valid masks and the stored actions along the intent stage's draw of the run."""
    storage = RunDirectory(config).open_trajectories()
    episodes = label_episodes(config, storage, torch.Generator().manual_seed(config["intent"]["seed"]))
    task, intent = load_task_actor(config), load_intent_model(config)
    q, qi, legal, valid = stored_action_values(episodes, task.module[0], intent, window=intent_window(config))
    actions = action_to_index(
        episodes.get("action"), registration(config).action_space, episodes.shape, q.shape[-1], "action"
    )
    return q, qi, legal, valid, actions


def _group_lines(rows: list[tuple]) -> list[str]:
    """The table and the rank correlations of settings evaluated on one set of checkpoints (one wish)."""
    config = rows[0][4]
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
        + " | ".join(f"measured {c}" for c in columns)
        + " |",
        "|---" * (9 + len(columns)) + "|",
    ]
    for name, s, p, measured, *_ in rows:
        lines.append(
            f"| {name} | {s['t_task']:.4g} | {s['t_min']:.4g} | {s['t_max']:.4g} | {s['eta']:.4g} | {s['slope']:.4g} | "
            f"{p.task_cost:.4g} | {p.intent_gain:.4g} | {p.overturned:.3f} | "
            + " | ".join(f"{measured[c]:.3f}" for c in columns)
            + " |"
        )
    cost = [-row[2].task_cost for row in rows]
    lines += [
        "",
        f"- Spearman's ρ, −predicted task cost against measured score: "
        f"{rank_correlation(cost, [row[3]['score'] for row in rows]):.3f}",
    ]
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
    parser.add_argument("--out", help="also write the tables here (markdown)")
    args = parser.parse_args()
    runs = sorted(p.parent.parent for p in Path(args.folder).glob("*/evaluation/results.json"))
    cache, rows, skipped = {}, [], []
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
        prediction = predict_greedy_fusion(*cache[key], **settings, fusion=fusion.get("operator", "geometric"))
        per_seed = evaluated["per_seed"]["dynamic"]
        measured = {name: sum(row[name] for row in per_seed) / len(per_seed) for name in per_seed[0]}
        rows.append((run.name, settings, prediction, measured, config, key))
    if not rows:
        raise SystemExit(f"error: no evaluated run with a dynamic row and its stored episodes under {args.folder}.")
    lines = []
    for key in dict.fromkeys(row[5] for row in rows):  # settings compare only on the same checkpoints (one wish)
        lines += _group_lines([row for row in rows if row[5] == key])
    lines += [f"skipped {line}" for line in skipped]
    text = "\n".join(lines)
    print(text)
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(
            f"`python recipes/predict_fusion.py {args.folder}` (stored episodes only; measured: the runs' dynamic rows)\n\n"
            + text
        )


if __name__ == "__main__":
    main()
