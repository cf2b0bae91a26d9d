"""Recipe `prediction_coverage`: how often a predicted front's 95 % retention interval holds the retention measured.

Usage: python recipes/prediction_coverage.py [--fronts results/prediction] [--out results/prediction/coverage.md]

Reads committed files only (no model, no environment step): each pair below is a predicted front
(``recipes/fusion_front.py ... --json``) and the evaluation of some of its candidates on tuning seeds
(``recipes/tune_fusion.py ... tune.out=FILE``, with a DQN row). A measured candidate is matched to its front's candidate by its
``T_min``, ``T_max`` and slope; its measured retention is its mean score over the DQN's mean score on the same seeds.
Prints a markdown table, the share of candidates whose measured retention lies in the predicted interval, the error
and rank correlation of the predictions, and how often the budget's reading (the interval's lower end at 0.95) agrees
with the measurement. ``--fronts DIR`` reads each front from ``DIR`` under the same relative path instead (e.g. the
same candidates predicted by another estimator); the measurements are always ``results/prediction``'s.
"""

import argparse
import json
from pathlib import Path

from torchrl_fusion.evaluation.statistics import rank_correlation
from torchrl_fusion.pipeline.cli import recipe_main

PREDICTION = Path(__file__).resolve().parents[1] / "results" / "prediction"

PAIRS = [  # (what, front, the tuning evaluation of some of its candidates), all on tuning seeds 900-901
    ("CartPole, RUDDER's values", "adherence/front_cartpole.json", "adherence/tune_cartpole_900.json"),
    ("CartPole, continuation", "intent_values/front_cartpole.json", "intent_values/tune_cartpole_cont_900.json"),
    ("Highway binary", "adherence/front_hw_bin.json", "adherence/tune_hw_binary_900.json"),
    ("Pong Table 5", "adherence/front_pong5.json", "adherence/tune_pong5_900.json"),
    ("Highway preference", "intent_values/front_hw_preference.json", "intent_values/tune_hw_pref_cont.json"),
    ("Highway mixed", "intent_values/front_hw_mixed.json", "intent_values/tune_hw_mixed_cont.json"),
    ("Highway avoidance", "intent_values/front_hw_avoidance.json", "intent_values/tune_hw_avoid_cont.json"),
]


BUDGET = 0.95  # the default retention budget, which the selection compares with the interval's lower end


def _setting(settings: dict) -> tuple:
    return round(settings["t_min"], 4), round(settings["t_max"], 4), round(settings["slope"], 3)


def coverage_rows(pairs=PAIRS, root: Path = PREDICTION, fronts: Path | None = None) -> list[dict]:
    """One row per measured candidate: its predicted retention and interval, and the retention measured; the fronts
    are read from ``fronts`` (default ``root``) under their relative paths."""
    rows = []
    for what, front_file, tune_file in pairs:
        front = json.loads(((fronts or root) / front_file).read_text())["front"]
        tuned = json.loads((root / tune_file).read_text())
        dqn = [entry for entry in tuned if entry["method"] == "dqn"]
        if not dqn:
            raise SystemExit(f"error: {tune_file} has no DQN row to measure the retention against.")
        reference = dqn[0]["metrics"]["score"][0]
        for entry in tuned:
            if entry["method"] != "dynamic":
                continue
            matches = [c for c in front if _setting(c["settings"]) == _setting(entry["fusion"])]
            if not matches:
                raise SystemExit(f"error: {tune_file}'s {entry['setting']} is no candidate of {front_file}.")
            candidate = matches[0]
            mean, low, high = entry["metrics"]["score"]
            rows.append(
                {
                    "what": what,
                    "candidate": f"{candidate.get('intent_values') or 'rudder'} "
                    f"{candidate['quantiles']['intent_decides']} / {candidate['quantiles']['task_decides']}",
                    "predicted": candidate["retention"],
                    "interval": tuple(candidate["retention_interval"]),
                    "measured": mean / reference,
                    "measured_interval": (low / reference, high / reference),
                }
            )
    return rows


def coverage_lines(rows: list[dict]) -> list[str]:
    lines = [
        "| front | candidate | predicted retention [95 %] | measured retention [95 %, 2 seeds] | measured in the interval |",
        "|---|---|---|---|---|",
    ]
    for row in rows:
        low, high = row["interval"]
        inside = low <= row["measured"] <= high
        verdict = "yes" if inside else ("no, measured above" if row["measured"] > high else "no, measured below")
        lines.append(
            f"| {row['what']} | {row['candidate']} | {row['predicted']:.3f} [{low:.3f}, {high:.3f}] | "
            f"{row['measured']:.3f} [{row['measured_interval'][0]:.3f}, {row['measured_interval'][1]:.3f}] | {verdict} |"
        )
    inside = [r for r in rows if r["interval"][0] <= r["measured"] <= r["interval"][1]]
    overlap = [
        r
        for r in rows
        if r["interval"][0] <= r["measured_interval"][1] and r["measured_interval"][0] <= r["interval"][1]
    ]
    errors = sorted(abs(r["predicted"] - r["measured"]) for r in rows)
    agree = [r for r in rows if (r["interval"][0] >= BUDGET) == (r["measured"] >= BUDGET)]
    lines += [
        "",
        f"- measured retention inside the predicted 95 % interval: {len(inside)} of {len(rows)}",
        f"- predicted and measured intervals overlapping: {len(overlap)} of {len(rows)}",
        f"- |predicted − measured|: mean {sum(errors) / len(errors):.3f}, median "
        f"{(errors[(len(errors) - 1) // 2] + errors[len(errors) // 2]) / 2:.3f}",
        f"- Spearman's ρ of predicted and measured retention, all fronts pooled: "
        f"{rank_correlation([r['predicted'] for r in rows], [r['measured'] for r in rows]):.3f}",
        f"- the budget's reading (lower end ≥ {BUDGET}) agrees with the measurement (measured ≥ {BUDGET}): "
        f"{len(agree)} of {len(rows)}",
    ]
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(prog="recipes/prediction_coverage.py", description=__doc__.splitlines()[0])
    parser.add_argument("--fronts", type=Path, help="read the fronts from here (default: results/prediction)")
    parser.add_argument("--out", type=Path, help="also write the table here (markdown)")
    args = parser.parse_args()
    text = "\n".join(coverage_lines(coverage_rows(fronts=args.fronts))) + "\n"
    print(text, end="")
    if args.out is not None:
        args.out.write_text(text)


if __name__ == "__main__":
    recipe_main(main)
