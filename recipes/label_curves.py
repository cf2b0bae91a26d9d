"""Recipe `label_curves`: dynamic fusion's wish adherence and task retention against the number of scored episodes and
how they were chosen (at random, or by active selection), over label draws, from committed evaluations only (no model,
no environment step).

Usage: python recipes/label_curves.py [--root results/label_budget] [--out results/label_budget/curves.md]

A run ``<prefix><selection>_e<budget>_s<draw>`` under ``--root`` (``graded_e150_s0``: 150 episodes chosen at random,
draw 0; ``active_e150_s0``: chosen by ``intent.active``; ``highway_`` prefix: Highway) holds dynamic fusion's
evaluation over seeds 100-109. Per budget and selection the table gives each draw's mean over the seeds, the mean over
draws with its 95 % t-interval over draws, the share of the full-label gain over DQN it keeps, the lowest retention
of any draw (dynamic's score over DQN's), and, where both selections ran the same draws, active minus random paired by
draw with its interval over draws.
"""

import argparse
import json
import re
from pathlib import Path

from torchrl_fusion.evaluation.statistics import interval
from torchrl_fusion.pipeline.cli import recipe_main

ROOT = Path(__file__).resolve().parents[1] / "results" / "label_budget"

GROUPS = [  # (what, run-name prefix, wish metric, DQN's evaluation, the full-label row's) — paths relative to --root
    (
        "grid preference, share of episodes reaching the checkpoint (1,500 scores: 1.000)",
        "",
        "desired_reached",
        None,  # each grid run evaluated DQN itself
        "../grid_table2/preference_calibrated",
    ),
    (
        "Highway preference, lane-2 steps an episode (2,000 scores)",
        "highway_",
        "desired_lane_visits",
        "../highway_scale/preference",
        "../highway_scale/preference_calibrated",
    ),
]

SELECTIONS = {"graded": "random", "active": "active"}


def _results(run: Path) -> dict:
    """A run's ``evaluation/results.json`` (its ``results`` means and, when kept, its ``per_seed`` rows)."""
    return json.loads((run / "evaluation" / "results.json").read_text())


def _mean(results: dict, method: str, metric: str) -> float:
    return results["results"][method][metric]["mean"]


def _paired(results: dict, dqn: dict, metric: str) -> dict | None:
    """Dynamic fusion against DQN seed by seed: the gain in ``metric`` and the retention (score ratio), each the mean
    and 95 % t-interval over seeds; None without both runs' per-seed rows."""
    mine, theirs = results.get("per_seed", {}).get("dynamic"), dqn.get("per_seed", {}).get("dqn")
    if not mine or not theirs or len(mine) != len(theirs):
        return None
    return {
        "gain": interval([a[metric] - b[metric] for a, b in zip(mine, theirs)]),
        "retention": interval([a["score"] / b["score"] for a, b in zip(mine, theirs)]),
    }


def curve_rows(root: Path = ROOT, groups=GROUPS) -> list[dict]:
    """One row per (group, budget, selection) that has runs under ``root``."""
    rows = []
    for what, prefix, metric, dqn_from, full_from in groups:
        pattern = re.compile(rf"^{re.escape(prefix)}(graded|active)_e(\d+)_s(\d+)$")
        runs: dict[tuple[int, str], dict[int, Path]] = {}
        for run in sorted(root.iterdir()):
            match = pattern.match(run.name)
            if match and (run / "evaluation" / "results.json").exists():
                kind, budget, draw = match.groups()
                runs.setdefault((int(budget), SELECTIONS[kind]), {})[int(draw)] = run
        if not runs:
            continue
        reference = _results(root / dqn_from) if dqn_from else None
        full = _results(root / full_from)
        for (budget, selection), draws in sorted(runs.items()):
            values, retentions, dqn_values, paired = {}, [], [], {}
            for draw, run in sorted(draws.items()):
                results = _results(run)
                dqn = reference or results  # the same task checkpoint and seeds in every run: one DQN
                values[draw] = _mean(results, "dynamic", metric)
                paired[draw] = _paired(results, dqn, metric)
                retentions.append(_mean(results, "dynamic", "score") / _mean(dqn, "dqn", "score"))
                dqn_values.append(_mean(dqn, "dqn", metric))
            dqn_value = sum(dqn_values) / len(dqn_values)
            full_dqn = reference or full
            full_gain = _mean(full, "dynamic", metric) - _mean(full_dqn, "dqn", metric)
            mean, low, high = interval(list(values.values()))
            rows.append(
                {
                    "what": what,
                    "budget": budget,
                    "selection": selection,
                    "draws": values,
                    "mean": mean,
                    "interval": (low, high),
                    "kept": (mean - dqn_value) / full_gain,
                    "dqn": dqn_value,
                    "lowest_retention": min(retentions),
                    "per_draw": paired,
                }
            )
    for row in rows:  # active − random, paired by draw
        if row["selection"] != "active":
            continue
        random = [r for r in rows if (r["what"], r["budget"], r["selection"]) == (row["what"], row["budget"], "random")]
        common = sorted(set(row["draws"]) & set(random[0]["draws"])) if random else []
        if len(common) >= 2:
            row["versus_random"] = interval([row["draws"][d] - random[0]["draws"][d] for d in common])
            row["paired_draws"] = len(common)
    return rows


def _number(value: float) -> str:
    return f"{value:.3f}"


def render(rows: list[dict]) -> str:
    lines = []
    for what in dict.fromkeys(row["what"] for row in rows):
        group = [row for row in rows if row["what"] == what]
        lines += [
            f"### {what}",
            "",
            f"DQN: {_number(group[0]['dqn'])}. Each draw: dynamic fusion's mean over seeds 100-109.",
            "",
            "| labels | chosen | draws | mean over draws (95 % over draws) | kept of the full-label gain | lowest "
            "retention | active − random, paired (95 %) |",
            "|---|---|---|---|---|---|---|",
        ]
        for row in group:
            draws = ", ".join(_number(v) for v in row["draws"].values())
            low, high = row["interval"]
            spread = f"{_number(row['mean'])} [{_number(low)}, {_number(high)}]" if len(row["draws"]) > 1 else "—"
            versus = "—"
            if "versus_random" in row:
                mean, low, high = row["versus_random"]
                versus = f"{mean:+.3f} [{low:+.3f}, {high:+.3f}] ({row['paired_draws']} draws)"
            lines.append(
                f"| {row['budget']} | {row['selection']} | {draws} | {spread} | {row['kept']:.2f} | "
                f"{row['lowest_retention']:.3f} | {versus} |"
            )
        per_draw = [(row, draw, p) for row in group for draw, p in row["per_draw"].items() if p is not None]
        if per_draw:
            lines += [
                "",
                "Each draw against DQN, seed by seed (95 % over seeds):",
                "",
                "| labels | chosen | draw | gain over DQN | retention |",
                "|---|---|---|---|---|",
            ]
            for row, draw, p in per_draw:
                (g, gl, gh), (r, rl, rh) = p["gain"], p["retention"]
                lines.append(
                    f"| {row['budget']} | {row['selection']} | {draw} | {g:+.3f} [{gl:+.3f}, {gh:+.3f}] | "
                    f"{r:.3f} [{rl:.3f}, {rh:.3f}] |"
                )
        lines.append("")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(prog="recipes/label_curves.py", description=__doc__.splitlines()[0])
    parser.add_argument("--root", type=Path, default=ROOT, help="the runs' folder (default: results/label_budget)")
    parser.add_argument("--out", type=Path, help="also write the table here (markdown)")
    args = parser.parse_args()
    text = render(curve_rows(args.root))
    print(text)
    if args.out:
        args.out.write_text(text + "\n")


if __name__ == "__main__":
    recipe_main(main)
