"""recipes/tune_fusion.py: fusion settings over a grid, on tuning seeds only."""

import json
import re

import recipe_runs

RECIPE = "recipes/tune_fusion.py"
GRID_RUN = "results/grid_table2/preference.yaml"  # committed checkpoints; reported seeds 100…109


def run_recipe(monkeypatch, *args):
    recipe_runs.run_recipe(monkeypatch, RECIPE, *args)


def refused(monkeypatch, capsys, *args) -> str:
    return recipe_runs.refused(monkeypatch, capsys, RECIPE, *args)


def test_refuses_tuning_seeds_that_are_reported(monkeypatch, capsys):
    assert re.search(
        r"tuning seeds 108…110 overlap the seeds .* reports \(100…109\): \[108, 109\]",
        refused(monkeypatch, capsys, f"tune.config={GRID_RUN}", "tune.seed=108", "tune.seeds=3"),
    )


def test_refuses_a_malformed_grid_and_a_missing_seed(monkeypatch, capsys):
    assert re.search(
        r"tune.grid entries are section.key: \[values\], got fusion: \[\]",
        refused(monkeypatch, capsys, f"tune.config={GRID_RUN}", "tune.seed=900", "tune.grid={fusion: []}"),
    )
    assert "tune.seed must be a tuning seed" in refused(monkeypatch, capsys, f"tune.config={GRID_RUN}")
    # A setting of the runs is checked against the pipeline's schema, as a stage recipe checks it.
    assert "did you mean fusion.t_max" in refused(
        monkeypatch, capsys, f"tune.config={GRID_RUN}", "tune.seed=900", "fusion.t_mx=2"
    )


def test_a_grid_on_the_committed_grid_run(monkeypatch, tmp_path, capsys):
    out = tmp_path / "tune.json"
    run_recipe(
        monkeypatch, f"tune.config={GRID_RUN}", "tune.seed=900", "tune.seeds=2", "tune.episodes=4",
        "tune.grid={fusion.t_max: [0.5, 1.0]}", "tune.baselines=[dqn]", f"tune.out={out}",
    )  # fmt: skip
    rows = json.loads(out.read_text())
    assert [r["setting"] for r in rows] == ["dqn", "fusion.t_max=0.5", "fusion.t_max=1.0"]
    assert [r["fusion"]["t_max"] for r in rows[1:]] == [0.5, 1.0]
    assert rows[1]["sources"]["t_max"] == "explicit" and rows[1]["sources"]["t_min"] == "explicit"
    mean, low, high = rows[0]["metrics"]["score"]
    assert low <= mean <= high
    printed = capsys.readouterr().out
    assert "2 seeds × 4 episodes (seeds 900…901)" in printed and "| fusion.t_max=1.0 |" in printed
