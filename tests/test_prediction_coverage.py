"""recipes/prediction_coverage.py: a front's predicted retention intervals against the retention measured on tuning
seeds, matched by setting."""

import json
import runpy

import pytest
import recipe_runs

RECIPE = "recipes/prediction_coverage.py"


def _candidate(t_min, retention, interval):
    settings = {"t_task": 0.1, "t_min": t_min, "t_max": 1.0, "eta": 0.0, "slope": 5.0}
    quantiles = {"intent_decides": 0.5, "task_decides": t_min}
    return {"settings": settings, "quantiles": quantiles, "retention": retention, "retention_interval": interval}


def _measured(method, t_min, score):
    fusion = {"t_min": t_min, "t_max": 1.0, "slope": 5.0}
    return {"setting": f"{method} {t_min}", "method": method, "fusion": fusion, "metrics": {"score": score}}


def test_measured_retention_is_matched_by_setting_and_counted(tmp_path):
    front = {"front": [_candidate(0.25, 0.9, [0.85, 0.95]), _candidate(0.5, 0.99, [0.97, 1.0])]}
    tuned = [
        _measured("dqn", 0.25, [10.0, 9.0, 11.0]),
        _measured("dynamic", 0.5, [9.0, 8.0, 10.0]),  # retention 0.9: below [0.97, 1.0], the intervals overlap
        _measured("dynamic", 0.25, [9.2, 9.0, 9.4]),  # 0.92: inside [0.85, 0.95]
    ]
    (tmp_path / "front.json").write_text(json.dumps(front))
    (tmp_path / "tune.json").write_text(json.dumps(tuned))
    recipe = runpy.run_path(RECIPE)
    rows = recipe["coverage_rows"]([("toy", "front.json", "tune.json")], tmp_path)
    assert [r["measured"] for r in rows] == pytest.approx([0.9, 0.92])
    assert rows[0]["interval"] == (0.97, 1.0) and rows[0]["measured_interval"] == pytest.approx((0.8, 1.0))
    lines = recipe["coverage_lines"](rows)
    assert "no, measured below" in lines[2] and lines[3].endswith("| yes |")
    summary = "\n".join(lines[-5:])
    assert "inside the predicted 95 % interval: 1 of 2" in summary and "overlapping: 2 of 2" in summary
    assert "|predicted − measured|: mean 0.055, median 0.055" in summary
    # 0.5's lower end keeps the budget but its measurement does not; 0.25's does neither.
    assert "agrees with the measurement (measured ≥ 0.95): 1 of 2" in summary
    # Another estimator's front of the same candidates, read from its own folder.
    other = tmp_path / "other"
    other.mkdir()
    front["front"][0]["retention"] = 0.92
    (other / "front.json").write_text(json.dumps(front))
    again = recipe["coverage_rows"]([("toy", "front.json", "tune.json")], tmp_path, fronts=other)
    assert [r["predicted"] for r in again] == [0.99, 0.92]
    assert [r["measured"] for r in again] == pytest.approx([0.9, 0.92])


def test_a_measured_setting_that_is_no_candidate_is_refused(tmp_path):
    (tmp_path / "front.json").write_text(json.dumps({"front": [_candidate(0.25, 0.9, [0.85, 0.95])]}))
    tuned = [_measured("dqn", 0.25, [10.0, 9.0, 11.0]), _measured("dynamic", 0.75, [9.0, 8.0, 10.0])]
    (tmp_path / "tune.json").write_text(json.dumps(tuned))
    recipe = runpy.run_path(RECIPE)
    with pytest.raises(SystemExit, match="no candidate of front.json"):
        recipe["coverage_rows"]([("toy", "front.json", "tune.json")], tmp_path)


def test_the_committed_fronts_are_read(monkeypatch, tmp_path, capsys):
    out = tmp_path / "coverage.md"
    recipe_runs.run_recipe(monkeypatch, RECIPE, "--out", str(out))
    text = out.read_text()
    assert text == capsys.readouterr().out
    assert "inside the predicted 95 % interval:" in text and text.count("| CartPole") == 12
