"""The predicted front's wall time from a run's stored data (what ``recipes/fusion_front.py`` computes).

Usage: python -m benchmarks.bench_front [--out benchmarks/front.json]

For the committed grid (Table 2, mixed) and Pong (Table 5) runs: the seconds of
:func:`torchrl_fusion.pipeline.calibration.predicted_choice` (six candidate settings calibrated, replayed, and their
retention predicted) with the joint estimator at 1 and 3 fits per policy, after the inputs are loaded, with the
default fitted adherence (one more joint fit, of r') and, at 3 fits, with the first-order one — all on RUDDER's
intent values alone (``fusion.intent_values=rudder``) — and at 3 fits with ``fusion.intent_values=auto`` (the
default: twelve candidates, on both sources of values), its continuation values fitted beforehand (their one-off
fit is timed apart); and the closed-form estimator (``retention_estimator=linear``, 3 draws of random features) on
RUDDER's values and under ``auto``. One run each: a measurement, not a test.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import torch

from benchmarks.common import machine_description
from torchrl_fusion.pipeline import load_config
from torchrl_fusion.pipeline.calibration import predicted_choice
from torchrl_fusion.pipeline.fusion_intent import calibration_inputs, load_fusion_intent

RUNS = {"grid mixed": "results/grid_table2/mixed.yaml", "pong table 5": "results/pong_table5/preference.yaml"}


def front_seconds(
    config_path: str, fits: int, adherence: str = "fitted", values: str = "rudder", estimator: str = "joint"
) -> dict:
    """Seconds to compute the predicted front of ``config_path``'s run with ``fits`` fits per policy."""
    run_dir = Path(tempfile.mkdtemp(prefix="bench_front_"))  # the continuation's checkpoint goes here, not in results/
    config = load_config(
        Path(config_path),
        [
            f"fusion.calibration.prediction_fits={fits}",
            f"fusion.calibration.adherence_estimator={adherence}",
            f"fusion.intent_values={values}",
            f"fusion.calibration.retention_estimator={estimator}",
        ],
    )
    config["run"] = {**config["run"], "dir": str(run_dir), "inherit": [config["run"]["dir"], *config["run"]["inherit"]]}
    _, episodes, task_module, intent = calibration_inputs(config)
    continuation_seconds = None
    if values == "auto":
        started = time.perf_counter()
        load_fusion_intent(config, (episodes, task_module, intent), values="task_continuation")
        continuation_seconds = time.perf_counter() - started
    rules = config["fusion"]["calibration"]
    started = time.perf_counter()
    front, _, _ = predicted_choice(
        config, episodes, task_module, intent, rules["retention_budget"], rules["fitted_updates"]
    )
    return {
        "seconds": time.perf_counter() - started,
        "transitions": int(episodes.get("mask").sum()),
        "candidates": len(front),
        "fits": fits,
        "adherence": adherence,
        "intent_values": values,
        "retention_estimator": estimator,
        "continuation_fit_seconds": continuation_seconds,
        "updates": rules["fitted_updates"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(Path(__file__).with_name("front.json")))
    args = parser.parse_args()
    results = {}
    for name, path in RUNS.items():
        for fits, adherence, values, estimator in (
            (1, "fitted", "rudder", "joint"),
            (3, "fitted", "rudder", "joint"),
            (3, "first_order", "rudder", "joint"),
            (3, "fitted", "auto", "joint"),
            (3, "fitted", "rudder", "linear"),
            (3, "fitted", "auto", "linear"),
        ):
            label = (
                f"{name}, {fits} fit{'s' if fits > 1 else ''}"
                + (", first-order adherence" if adherence != "fitted" else "")
                + (", intent_values auto" if values == "auto" else "")
                + (", linear" if estimator == "linear" else "")
            )
            row = results[label] = front_seconds(path, fits, adherence, values, estimator)
            print(
                f"{label:<45}: {row['seconds']:6.1f} s ({row['transitions']} stored transitions, "
                f"{row['candidates']} candidates + the reference, {row['updates']} updates; target < 10 s)",
                flush=True,
            )
    payload = {"machine": machine_description(), "torch": torch.__version__, "results": results}
    Path(args.out).write_text(json.dumps(payload, indent=2) + "\n")


if __name__ == "__main__":
    main()
