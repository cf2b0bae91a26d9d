"""recipes/label_curves.py: the label-budget runs grouped by budget and selection, over draws, paired by draw."""

import json
import runpy
from pathlib import Path

import pytest

RECIPE = str(Path(__file__).resolve().parents[1] / "recipes" / "label_curves.py")


def _run(root: Path, name: str, dynamic: float, score: float = 1.0, dqn: float | None = 0.2) -> None:
    results = {"dynamic": {"reached": {"mean": dynamic}, "score": {"mean": score}}}
    # Two seeds, the mean's value ± 0.1 each (DQN: ± 0.05), so a paired gain has a spread.
    per_seed = {"dynamic": [{"reached": dynamic + d, "score": score} for d in (-0.1, 0.1)]}
    if dqn is not None:
        results["dqn"] = {"reached": {"mean": dqn}, "score": {"mean": 1.0}}
        per_seed["dqn"] = [{"reached": dqn + d, "score": 1.0} for d in (-0.05, 0.05)]
    (root / name / "evaluation").mkdir(parents=True)
    (root / name / "evaluation" / "results.json").write_text(json.dumps({"results": results, "per_seed": per_seed}))


def test_each_budget_and_selection_is_summarised_over_draws_and_active_is_paired_with_random(tmp_path):
    curves = runpy.run_path(RECIPE)
    for name, dynamic, score in [
        ("graded_e50_s0", 0.6, 1.0),
        ("graded_e50_s1", 0.8, 0.98),
        ("active_e50_s0", 0.9, 1.0),
        ("active_e50_s1", 0.9, 1.0),
        ("active_e150_s0", 1.0, 1.0),
        ("other_e50_s0", 0.0, 1.0),  # not a selection: ignored
    ]:
        _run(tmp_path, name, dynamic, score)
    _run(tmp_path, "full", 1.2)
    groups = [("grid", "", "reached", None, "full")]
    rows = {(r["budget"], r["selection"]): r for r in curves["curve_rows"](tmp_path, groups)}
    assert set(rows) == {(50, "random"), (50, "active"), (150, "active")}
    random, active = rows[50, "random"], rows[50, "active"]
    assert random["draws"] == {0: 0.6, 1: 0.8} and random["mean"] == pytest.approx(0.7)
    assert random["kept"] == pytest.approx((0.7 - 0.2) / (1.2 - 0.2)) and random["lowest_retention"] == 0.98
    mean, low, high = active["versus_random"]  # draws 0 and 1: +0.3 and +0.1
    assert mean == pytest.approx(0.2) and low < 0.2 < high and active["paired_draws"] == 2
    assert "versus_random" not in rows[150, "active"]  # no random run at 150 to pair with
    gain, retention = random["per_draw"][1]["gain"], random["per_draw"][1]["retention"]  # 0.8 − 0.2 by seed
    assert gain[0] == pytest.approx(0.6) and gain[1] < 0.6 < gain[2] and retention[:1] == (pytest.approx(0.98),)
    table = curves["render"](list(rows.values()))
    assert "| 50 | random | 1 | +0.600 [" in table
    assert "| 50 | active | 0.900, 0.900 | 0.900 [0.900, 0.900] | 0.70 | 1.000 | +0.200 [" in table
