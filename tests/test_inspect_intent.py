"""recipes/inspect_intent.py: greedy action shares and danger gaps along stored episodes, no env step."""

import json
import re

import pytest
import recipe_runs

RECIPE = "recipes/inspect_intent.py"
GRID_RUN = "results/grid_table2/preference.yaml"  # committed checkpoints and the grid task run's storage


def run_recipe(monkeypatch, *args):
    recipe_runs.run_recipe(monkeypatch, RECIPE, *args)


def refused(monkeypatch, capsys, *args) -> str:
    return recipe_runs.refused(monkeypatch, capsys, RECIPE, *args)


def test_shares_and_gaps_on_the_committed_grid_run(monkeypatch, tmp_path, capsys):
    out = tmp_path / "inspect.json"
    run_recipe(
        monkeypatch, GRID_RUN, "--episodes", "50", "--group-by", "in_desired",
        "--event", "in_desired", "--within", "2", "--compare", "0,1", "--out", str(out),
    )  # fmt: skip
    report = json.loads(out.read_text())
    rows = {(r["steps"], r["who"]): r for r in report["shares"]}
    for row in report["shares"]:
        assert sum(row["percent"]) == pytest.approx(100.0, abs=0.05)
    for who in ("intent argmax Q′", "task argmax Q", "stored"):  # the groups partition the valid steps
        assert rows["in_desired = False", who]["n"] + rows["in_desired = True", who]["n"] == report["steps"]
    assert [g["steps"] for g in report["gaps"]] == ["in_desired follows", "otherwise"]
    assert sum(g["n"] for g in report["gaps"]) == report["steps"]
    assert "| all (" in capsys.readouterr().out


def test_an_event_needs_two_actions_to_compare(monkeypatch, capsys):
    assert re.search("--event needs --compare", refused(monkeypatch, capsys, GRID_RUN, "--event", "in_desired"))
    assert re.search(
        "actions are 0…3 here",
        refused(monkeypatch, capsys, GRID_RUN, "--episodes", "5", "--event", "in_desired", "--compare", "0,7"),
    )
    assert re.search(
        "--compare takes two action indices",
        refused(monkeypatch, capsys, GRID_RUN, "--event", "in_desired", "--compare", "3"),
    )


def test_steps_split_on_a_stored_value_above_a_threshold(monkeypatch, tmp_path, capsys):
    out = tmp_path / "inspect.json"
    run_recipe(monkeypatch, GRID_RUN, "--episodes", "50", "--above", "step=3", "--compare", "0,1", "--out", str(out))
    report = json.loads(out.read_text())
    above, rest = report["gaps"]  # the gaps on the split, and no event table without --event
    assert (above["steps"], rest["steps"]) == ("step > 3", "step ≤ 3")
    assert above["n"] + rest["n"] == report["steps"] and above["n"] > 0 and rest["n"] > 0
    shares = {r["steps"]: r["n"] for r in report["shares"] if r["who"] == "stored"}
    assert shares["step > 3"] == above["n"] and shares["step ≤ 3"] == rest["n"]
    assert re.search(
        "--above takes KEY=VALUE with a number VALUE", refused(monkeypatch, capsys, GRID_RUN, "--above", "step=fast")
    )
