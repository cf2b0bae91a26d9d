"""Fusion settings from stored data alone: the stated rules, scale covariance, determinism, bad input, no env step."""

import json
import math
from pathlib import Path

import pytest
import torch
from tensordict import TensorDict
from test_pipeline import TINY_GRID

from torchrl_fusion.calibration import calibrate_fusion, stored_action_values
from torchrl_fusion.modules.intent import IntentLSTM
from torchrl_fusion.pipeline import load_config, train_intent, train_task
from torchrl_fusion.pipeline.calibration import CALIBRATION_FILE, calibrate_run, resolve_fusion
from torchrl_fusion.pipeline.config import ConfigError, apply_overrides
from torchrl_fusion.testing import tabular_q_module

# Under pytest-xdist: the module-scoped trained run, built once on one worker.
pytestmark = pytest.mark.xdist_group("calibration_trained_run")

NUM_STATES, NUM_ACTIONS = 400, 3


def _episodes(num_episodes=40, horizon=7, seed=0, scores=None):
    """Stored episodes over one-hot states, a distinct state per step (so quantiles over states are exact), with random
    actions, ragged lengths and scores."""
    generator = torch.Generator().manual_seed(seed)
    states = torch.randperm(NUM_STATES, generator=generator)[: num_episodes * horizon].reshape(num_episodes, horizon)
    lengths = torch.randint(3, horizon + 1, (num_episodes,), generator=generator)
    mask = torch.arange(horizon) < lengths.unsqueeze(-1)
    if scores is None:
        scores = torch.rand(num_episodes, generator=generator)
    return TensorDict(
        {
            "observation": torch.nn.functional.one_hot(states, NUM_STATES).float(),
            "action": torch.randint(NUM_ACTIONS, (num_episodes, horizon), generator=generator),
            "mask": mask,
            "score": scores.reshape(-1, 1).expand(num_episodes, horizon).clone(),
        },
        batch_size=[num_episodes, horizon],
    )


def _tables(seed=1):
    generator = torch.Generator().manual_seed(seed)
    return torch.randn(NUM_STATES, NUM_ACTIONS, generator=generator), torch.randn(
        NUM_STATES, NUM_ACTIONS, generator=generator
    )


def _modules(task_table, intent_table):
    return tabular_q_module(task_table, "action_value"), tabular_q_module(intent_table, "intent_action_value")


def _normalized_entropy(values, temperature):
    log_prob = torch.log_softmax(values.double() / temperature, -1)
    return float((-(log_prob.exp() * log_prob).sum(-1) / math.log(values.shape[-1])).mean())


def test_chosen_values_satisfy_the_stated_rules():
    episodes = _episodes()
    task_table, intent_table = _tables()
    modules = _modules(task_table, intent_table)
    calibration = calibrate_fusion(episodes, *modules, intent_decides=0.5, task_decides=0.75, slope_factor=0.3)
    valid = episodes["mask"]
    states = episodes["observation"].argmax(-1)[valid]
    q, qi = task_table[states].double(), intent_table[states].double()
    # Rule 1: the task policy's mean normalised entropy on the stored states is the target.
    assert _normalized_entropy(q, calibration.t_task) == pytest.approx(0.5, abs=1e-6)
    # Rule 2: at T_min the intent overturns the task's greedy action in half of the conflict states, at T_max in a quarter.
    greedy = q.argmax(-1)
    conflict = qi.argmax(-1) != greedy

    def overturned(temperature):
        fused = (q / calibration.t_task + qi / temperature).argmax(-1)
        return float((fused[conflict] != greedy[conflict]).double().mean())

    assert overturned(calibration.t_min * 1.0001) == pytest.approx(0.5, abs=0.02)
    assert overturned(calibration.t_max * 1.0001) == pytest.approx(0.25, abs=0.02)
    assert overturned(calibration.t_min / 10) > overturned(calibration.t_max * 10)
    # Rule 3: m · median |r'| = 0.3, with r' = Q'(a_t) − mean_a Q'(a) along the stored actions.
    actions = episodes["action"][valid]
    shifted = qi.gather(-1, actions.unsqueeze(-1)).squeeze(-1) - qi.mean(-1)
    assert calibration.slope * float(shifted.abs().median()) == pytest.approx(0.3, rel=1e-6)
    # Rule 4: η = 0, or (eta_rule="midpoint") the midpoint of the median final g of the top- and bottom-quartile episodes.
    assert calibration.eta == 0.0
    calibration = calibrate_fusion(episodes, *modules, eta_rule="midpoint")
    per_step = torch.zeros(valid.shape, dtype=torch.float64)
    per_step[valid] = shifted
    final_g, scores = per_step.sum(-1), episodes["score"][:, 0].double()
    high, low = scores >= scores.quantile(0.75), scores <= scores.quantile(0.25)
    assert calibration.eta == pytest.approx(
        0.5 * (float(final_g[high].median()) + float(final_g[low].median())), rel=1e-9
    )
    assert calibration.measured["episodes"] == 40 and calibration.measured["steps"] == int(valid.sum())
    assert 0 <= calibration.measured["g_auc"] <= 1


def test_scale_covariance():
    episodes = _episodes()
    task_table, intent_table = _tables()
    base = calibrate_fusion(episodes, *_modules(task_table, intent_table))
    scaled_task = calibrate_fusion(episodes, *_modules(7.0 * task_table, intent_table))
    scaled_intent = calibrate_fusion(episodes, *_modules(task_table, 0.2 * intent_table))
    assert scaled_task.t_task == pytest.approx(7.0 * base.t_task, rel=1e-5)
    for name in ("t_min", "t_max", "eta", "slope"):
        assert getattr(scaled_task, name) == pytest.approx(getattr(base, name), rel=1e-5), name
    assert scaled_intent.t_task == pytest.approx(base.t_task, rel=1e-6)
    for name in ("t_min", "t_max"):
        assert getattr(scaled_intent, name) == pytest.approx(0.2 * getattr(base, name), rel=1e-5), name
    assert scaled_intent.measured["eta_midpoint"] == pytest.approx(0.2 * base.measured["eta_midpoint"], rel=1e-5)
    assert scaled_intent.slope == pytest.approx(base.slope / 0.2, rel=1e-5)


def test_deterministic():
    episodes = _episodes()
    modules = _modules(*_tables())
    assert calibrate_fusion(episodes, *modules).to_dict() == calibrate_fusion(episodes.clone(), *modules).to_dict()


def test_a_task_temperature_from_an_earlier_call_gives_the_same_calibration():
    # Rule 1 reads only the task's values: the front searches T_φ once for all its candidates.
    episodes = _episodes()
    modules = _modules(*_tables())
    first = calibrate_fusion(episodes, *modules)
    other = calibrate_fusion(episodes, *modules, intent_decides=0.9, task_temperature=first.t_task)
    assert other.to_dict() == calibrate_fusion(episodes, *modules, intent_decides=0.9).to_dict()
    for bad in (0.0, float("nan")):
        with pytest.raises(ValueError, match="task_temperature"):
            calibrate_fusion(episodes, *modules, task_temperature=bad)


def test_recurrent_intent_values_follow_the_stored_actions():
    """Q' along a stored episode, replayed step by step, equals the intent model's sequence-mode values."""
    torch.manual_seed(0)
    model = IntentLSTM(num_features=NUM_STATES, num_actions=NUM_ACTIONS, hidden_size=8)
    episodes = _episodes(num_episodes=5)
    task = tabular_q_module(_tables()[0], "action_value")
    _, q_intent, legal, valid = stored_action_values(episodes, task, model)
    from torchrl.modules import set_recurrent_mode

    with set_recurrent_mode(True):
        values = model(episodes.clone())["intent_value"].squeeze(-1)
    taken = q_intent.gather(-1, episodes["action"].unsqueeze(-1)).squeeze(-1)
    torch.testing.assert_close(taken[valid], values[valid], rtol=1e-5, atol=1e-5)
    assert legal.all()


def test_action_mask_restricts_the_rules_to_legal_actions():
    episodes = _episodes()
    task_table, intent_table = _tables()
    intent_table = intent_table.clone()
    intent_table[:, 2] = 100.0  # the intent's favourite action is never legal
    mask = torch.ones(*episodes.shape, NUM_ACTIONS, dtype=torch.bool)
    mask[..., 2] = False
    episodes.set("action_mask", mask)
    episodes["action"] = episodes["action"] % 2
    calibration = calibrate_fusion(episodes, *_modules(task_table, intent_table))
    assert calibration.measured["intent_spread"]["q90"] < 10  # the illegal 100 never enters a spread


@pytest.mark.parametrize(
    "case, match",
    [
        ("empty", "no stored episode"),
        ("unscored", "scored episodes"),
        ("constant_q", "zero spread"),
        ("constant_intent", "zero spread"),
        ("same_scores", "same score"),
        ("agreeing", "never prefers another action"),
    ],
)
def test_bad_input_is_a_clear_error(case, match):
    episodes = _episodes()
    task_table, intent_table = _tables()
    if case == "empty":
        episodes = episodes[:0]
    elif case == "unscored":
        episodes = episodes.exclude("score")
    elif case == "constant_q":
        task_table = torch.ones_like(task_table)
    elif case == "constant_intent":
        intent_table = torch.zeros_like(intent_table)
    elif case == "same_scores":
        episodes["score"] = torch.ones_like(episodes["score"])
    elif case == "agreeing":
        intent_table = 3.0 * task_table
    with pytest.raises((ValueError, KeyError), match=match):
        calibrate_fusion(episodes, *_modules(task_table, intent_table))


def test_rule_constants_are_checked():
    episodes = _episodes()
    with pytest.raises(ValueError, match="intent_decides"):
        calibrate_fusion(episodes, *_modules(*_tables()), intent_decides=1.5)
    with pytest.raises(ConfigError, match="fusion.calibration.task_decides"):
        load_config("quickstart", ["fusion.calibration.task_decides=0"])


# The pipeline tests' tiny grid run, on one seed and the methods the fusion settings change.
TINY = [
    *(o for o in TINY_GRID if not o.startswith("evaluate.seeds=")),
    "evaluate.seeds=1",
    "evaluate.methods=[dqn,static,dynamic]",
]


@pytest.fixture(scope="module")
def trained_run(tmp_path_factory):
    config = load_config("quickstart", [f"run.dir={tmp_path_factory.mktemp('calibrated')}", *TINY])
    train_task(config)
    train_intent(config)
    return config


def test_pipeline_calibration_steps_no_env_and_is_cached(trained_run, monkeypatch, capsys):
    from torchrl_fusion.envs import GridNavigationEnv

    steps = []
    original = GridNavigationEnv._step
    monkeypatch.setattr(GridNavigationEnv, "_step", lambda env, td: steps.append(1) or original(env, td))
    payload = calibrate_run(trained_run)
    assert not steps, "calibration stepped an environment"
    path = Path(trained_run["run"]["dir"], CALIBRATION_FILE)
    saved = json.loads(path.read_text())
    assert saved["settings"] == payload["settings"] and set(saved["inputs"]) == {
        "task_sha256",
        "intent_sha256",
        "rules",
        "intent",
        "fusion_operator",  # the default selection replays the operator along the stored episodes
        "intent_values",  # auto, the default: the front compares the continuation values too
        "continuation_updates",
        "budget",  # auto, the default: a task-advantage budget where no candidate is predicted within the retention one
        "dense_rewards",  # ... and the task rewards most stored steps
    }
    assert saved["selection"]["select"] == "predicted"
    # Reused without the storage while the checkpoints are unchanged; recomputed (and refused without it) otherwise.
    storage = Path(trained_run["run"]["dir"], "trajectories")
    hidden = storage.with_name("trajectories_hidden")
    storage.rename(hidden)
    try:
        assert calibrate_run(trained_run)["settings"] == payload["settings"]
        other_rules = apply_overrides(trained_run, ["fusion.calibration.task_entropy=0.3"])
        with pytest.raises(FileNotFoundError, match="stored trajectories"):
            calibrate_run(other_rules)
    finally:
        hidden.rename(storage)
    assert calibrate_run(other_rules)["settings"]["t_task"] < payload["settings"]["t_task"]  # lower entropy: colder
    # A cached file whose settings are damaged (missing, NaN) is not trusted: recomputed from the storage.
    calibrate_run(trained_run)
    for damage in ({"settings": {**payload["settings"], "t_min": float("nan")}}, {"settings": None}):
        path.write_text(json.dumps({**json.loads(path.read_text()), **damage}))
        capsys.readouterr()
        assert calibrate_run(trained_run)["settings"] == payload["settings"]
        assert "settings are missing or not finite numbers; recomputing" in capsys.readouterr().out


def test_explicit_settings_win_and_calibrate_false_means_the_papers(trained_run):
    config, sources = resolve_fusion(apply_overrides(trained_run, ["fusion.t_max=0.75"]))
    assert config["fusion"]["t_max"] == 0.75 and sources["settings"]["t_max"] == "explicit"
    assert sources["settings"]["t_task"] == "calibrated" and sources["calibration"] is not None
    config, sources = resolve_fusion(apply_overrides(trained_run, ["fusion.calibrate=false"]))
    assert config["fusion"]["t_task"] == 0.4 and config["fusion"]["t_max"] == 10.0 and sources["calibration"] is None
    assert set(sources["settings"].values()) == {"paper"}
    with pytest.raises(ConfigError, match="exceeds fusion.t_max"):
        resolve_fusion(apply_overrides(trained_run, ["fusion.t_min=50.0"]))


def test_evaluation_reports_the_calibrated_settings(trained_run):
    from torchrl_fusion.pipeline import evaluate

    out = evaluate(trained_run)
    results = json.loads(Path(trained_run["run"]["dir"], "evaluation/results.json").read_text())
    assert results["fusion"] == out["fusion"] and all(
        isinstance(results["fusion"][k], float) for k in ("t_task", "t_min")
    )
    assert results["fusion_sources"]["t_min"] == "calibrated"
    assert results["calibration"]["settings"]["t_min"] == results["fusion"]["t_min"]
    assert "(calibrated)" in Path(trained_run["run"]["dir"], "evaluation/results.md").read_text()


def test_predicted_selection_chooses_the_most_wishful_candidate_within_budget(trained_run):
    """``fusion.calibration.select=predicted`` (the default): the front of candidate settings is stored with what each
    predicts; the chosen one has the largest predicted adherence (the fitted intent value, by default) among those
    whose predicted retention keeps the budget at its interval's lower end, else it is the rules' own setting."""
    from torchrl_fusion.calibration import CANDIDATE_QUANTILES

    config = apply_overrides(
        trained_run,
        [
            "fusion.calibration.select=predicted",
            "fusion.calibration.fitted_updates=40",
            "fusion.calibration.retention_budget=0.5",
            "fusion.calibration.prediction_gamma=0.99",
            "fusion.intent_values=rudder",  # one source of values (auto: test_auto_intent_values_...)
        ],
    )
    payload = calibrate_run(config)
    selection = payload["selection"]
    assert selection["prediction_gamma"] == 0.99
    front = selection["front"]
    assert len(front) == len(CANDIDATE_QUANTILES["intent_decides"]) * len(CANDIDATE_QUANTILES["task_decides"])
    chosen = front[selection["chosen"]]
    assert payload["settings"] == chosen["settings"]
    within = [c for c in front if c["retention"] is not None and c["retention_interval"][0] >= 0.5]
    assert selection["within_budget"] == bool(within)
    # The rules' own setting is one of the candidates.
    by_rules = apply_overrides(trained_run, ["fusion.calibration.select=rules"])
    rules = calibrate_run(by_rules)["settings"]
    assert any(c["settings"] == pytest.approx(rules) for c in front)
    if within:
        assert chosen["intent_value"] == max(c["intent_value"] for c in within)
    else:
        assert chosen["settings"] == pytest.approx(rules)
    # A budget nothing keeps, without a task-advantage budget: the rules' own setting, said so.
    strict = calibrate_run(apply_overrides(config, ["fusion.calibration.retention_budget=1.5", "fusion.budget=null"]))
    assert strict["settings"] == pytest.approx(rules) and strict["selection"]["within_budget"] is False
    assert "budget" not in strict and strict["selection"]["guarded_by_budget"] is False
    # fusion.budget=auto (the default) on the grid, whose reward comes at the target alone: no budget either.
    sparse = calibrate_run(apply_overrides(config, ["fusion.calibration.retention_budget=1.5"]))
    assert sparse["selection"]["reward_density"] < 0.5 and sparse["selection"]["guarded_by_budget"] is False
    assert sparse["settings"] == pytest.approx(rules) and "budget" not in sparse
    # A budget asked for: it keeps the retention, and the most wish-following candidate is chosen.
    guarded = calibrate_run(apply_overrides(config, ["fusion.calibration.retention_budget=1.5", "fusion.budget=0.9"]))
    assert guarded["budget"] == 0.9 and guarded["selection"]["guarded_by_budget"] is True
    guarded_front = guarded["selection"]["front"]
    assert guarded_front[guarded["selection"]["chosen"]]["intent_value"] == max(
        c["intent_value"] for c in guarded_front
    )
    # Its inputs differ from the rules' (a cached rules calibration is not reused for it, nor the reverse).
    assert (
        payload["inputs"]["rules"]["select"] == "predicted"
        and "select" not in calibrate_run(by_rules)["inputs"]["rules"]
    )
    with pytest.raises(ConfigError, match="fusion.calibration.select"):
        apply_overrides(trained_run, ["fusion.calibration.select=best"])
    with pytest.raises(ConfigError, match="retention_budget"):
        apply_overrides(trained_run, ["fusion.calibration.retention_budget=0"])
    with pytest.raises(ConfigError, match="prediction_gamma"):
        apply_overrides(trained_run, ["fusion.calibration.prediction_gamma=1.5"])
    with pytest.raises(ConfigError, match="retention_estimator"):
        apply_overrides(trained_run, ["fusion.calibration.retention_estimator=lstd"])
    with pytest.raises(ConfigError, match="prediction_horizon needs retention_estimator=joint"):
        apply_overrides(
            trained_run, ["fusion.calibration.retention_estimator=linear", "fusion.calibration.prediction_horizon=20"]
        )
    with pytest.raises(ConfigError, match="needs retention_estimator=joint"):
        apply_overrides(
            trained_run,
            [
                "fusion.calibration.retention_estimator=task_copy",
                "fusion.calibration.adherence_estimator=first_order",
                "fusion.calibration.prediction_horizon=20",
            ],
        )


def test_predicted_selection_by_each_retention_estimator(trained_run):
    """Every estimator gives every candidate a retention; the joint one, within a horizon, is undiscounted; the linear
    one values r' in the same solve."""
    for overrides in (
        ["fusion.calibration.retention_estimator=task_copy", "fusion.calibration.adherence_estimator=first_order"],
        ["fusion.calibration.prediction_horizon=20", "fusion.calibration.prediction_fits=2"],
        ["fusion.calibration.retention_estimator=linear", "fusion.calibration.prediction_fits=2"],
    ):
        config = apply_overrides(
            trained_run, ["fusion.calibration.select=predicted", "fusion.calibration.fitted_updates=30", *overrides]
        )
        selection = calibrate_run(config)["selection"]
        assert all(c["retention"] is not None for c in selection["front"])
        horizon = selection["prediction_horizon"]
        assert selection["prediction_gamma"] == (1.0 if horizon else config["task"]["gamma"])
        estimator = selection["retention_estimator"]
        assert estimator == ("joint" if horizon else "linear" if "linear" in overrides[0] else "task_copy")
        if estimator == "linear":  # adherence fitted (the default), from the same closed-form solve
            assert all(c["intent_value"] is not None for c in selection["front"])


def test_predicted_selection_by_the_fitted_intent_value(trained_run):
    """``adherence_estimator=fitted`` (the default): every candidate gets the fitted-Q value of r' following it (against the task's
    greedy policy) with an interval, and the choice within the budget maximises that instead of the first-order gain."""
    config = apply_overrides(
        trained_run,
        [
            "fusion.calibration.fitted_updates=40",
            "fusion.calibration.adherence_estimator=fitted",
            "fusion.calibration.retention_budget=0.1",
        ],
    )
    payload = calibrate_run(config)
    selection = payload["selection"]
    assert (
        selection["adherence_estimator"] == "fitted" and payload["inputs"]["rules"]["adherence_estimator"] == "fitted"
    )
    front = selection["front"]
    for candidate in front:
        low, high = candidate["intent_value_interval"]
        assert low <= candidate["intent_value"] <= high
    within = [c for c in front if c["retention_interval"][0] >= 0.1]
    if within:
        assert front[selection["chosen"]]["intent_value"] == max(c["intent_value"] for c in within)
    # First order keeps the inputs earlier predictions (all first order) were cached under.
    first_order = apply_overrides(trained_run, ["fusion.calibration.adherence_estimator=first_order"])
    assert "adherence_estimator" not in calibrate_run(first_order)["inputs"]["rules"]
    with pytest.raises(ConfigError, match="adherence_estimator must be one of"):
        apply_overrides(trained_run, ["fusion.calibration.adherence_estimator=exact"])
    with pytest.raises(ConfigError, match="set fusion.calibration.adherence_estimator=first_order"):
        apply_overrides(trained_run, ["fusion.calibration.retention_estimator=task_copy"])


def test_evaluation_prints_the_predicted_beside_the_measured_retention(trained_run, tmp_path):
    from torchrl_fusion.pipeline import evaluate
    from torchrl_fusion.pipeline.verdicts import verdict_block

    config = apply_overrides(
        trained_run,
        [
            f"run.dir={tmp_path}",
            f"run.inherit=[{trained_run['run']['dir']}]",
            "fusion.calibration.select=predicted",
            "fusion.calibration.fitted_updates=40",
        ],
    )
    result = evaluate(config)
    chosen = result["calibration"]["selection"]["chosen"]
    assert result["fusion"]["t_min"] == pytest.approx(chosen["settings"]["t_min"])
    line = next(line for line in verdict_block(config, result) if line.startswith("predicted before running"))
    assert f"retention {chosen['retention']:.3f}" in line and "measured" in line


def test_fusion_on_continuation_values_is_fitted_once_and_evaluated(trained_run, tmp_path, monkeypatch):
    """``fusion.intent_values=task_continuation``: fitted from the stored episodes before the evaluation's units run,
    saved as a checkpoint, reused while its inputs hold, and the calibration reads the same values."""
    import torchrl_fusion.pipeline.fusion_intent as fusion_intent
    from torchrl_fusion.calibration import ContinuationIntent
    from torchrl_fusion.pipeline import evaluate
    from torchrl_fusion.pipeline.fusion_intent import load_fusion_intent

    config = apply_overrides(
        trained_run,
        [
            f"run.dir={tmp_path}",
            f"run.inherit=[{trained_run['run']['dir']}]",
            "fusion.intent_values=task_continuation",
            "fusion.continuation_updates=30",
        ],
    )
    result = evaluate(config)
    checkpoint = tmp_path / "checkpoints" / "intent_continuation.pt"
    assert checkpoint.exists() and set(result["results"]) == {"dqn", "static", "dynamic"}
    saved = json.loads((tmp_path / "evaluation" / "results.json").read_text())
    assert saved["checkpoints"]["intent_continuation"] is not None
    assert json.loads((tmp_path / CALIBRATION_FILE).read_text())["inputs"]["intent_values"] == "task_continuation"
    # Reused, not refitted, while the checkpoints and the settings are unchanged.
    monkeypatch.setattr(fusion_intent, "fit_continuation_intent", lambda *a, **k: pytest.fail("refitted"))
    assert isinstance(load_fusion_intent(config), ContinuationIntent)
    rudder = apply_overrides(trained_run, ["fusion.intent_values=rudder"])
    assert not isinstance(load_fusion_intent(rudder), ContinuationIntent)  # the trained intent model
    # The paper's baselines read the trained model whatever the fusion reads (RUDDER's unit names it alone).
    from torchrl_fusion.pipeline.fusion_intent import intent_module_for

    assert isinstance(intent_module_for(config, "dynamic"), ContinuationIntent)
    assert all(isinstance(intent_module_for(config, m), IntentLSTM) for m in ("rudder", "dqn", "morl"))
    with pytest.raises(ConfigError, match="fusion.intent_values"):
        apply_overrides(trained_run, ["fusion.intent_values=other"])


def test_auto_intent_values_are_chosen_with_the_setting_by_the_front(trained_run, tmp_path):
    """``fusion.intent_values=auto``: every candidate enters the front twice, fused with the trained model's values and
    with their continuation under the task policy, all valued by the trained model's r' in the same fits; the choice
    names its values, the resolved config reads them, and without a prediction they are the trained model's."""
    from torchrl_fusion.calibration import ContinuationIntent
    from torchrl_fusion.pipeline.fusion_intent import load_fusion_intent

    overrides = [
        f"run.dir={tmp_path}",
        f"run.inherit=[{trained_run['run']['dir']}]",
        "fusion.intent_values=auto",
        "fusion.continuation_updates=30",
        "fusion.calibration.fitted_updates=40",
        "fusion.calibration.retention_budget=0.1",
    ]
    config = apply_overrides(trained_run, overrides)
    payload = calibrate_run(config)
    front, chosen = payload["selection"]["front"], payload["selection"]["chosen"]
    names = [c["intent_values"] for c in front]
    assert names == ["rudder"] * 6 + ["task_continuation"] * 6
    assert [c["quantiles"] for c in front[:6]] == [c["quantiles"] for c in front[6:]]
    within = [c for c in front if c["retention_interval"][0] >= 0.1]
    if within:
        assert front[chosen]["intent_value"] == max(c["intent_value"] for c in within)
    assert payload["intent_values"] == front[chosen]["intent_values"]
    assert payload["inputs"]["intent_values"] == "auto"
    from torchrl_fusion.pipeline.reporting import _calibration_summary

    assert _calibration_summary(payload)["intent_values"] == payload["intent_values"]  # results.json says which
    resolved, sources = resolve_fusion(config)
    assert resolved["fusion"]["intent_values"] == payload["intent_values"]
    assert sources["settings"]["intent_values"] == "calibrated"
    expected = ContinuationIntent if payload["intent_values"] == "task_continuation" else IntentLSTM
    assert isinstance(load_fusion_intent(resolved), expected)
    with pytest.raises(ValueError, match="intent_values=auto names no module"):
        load_fusion_intent(config)
    # No prediction, no choice: the trained model's values.
    by_rules = apply_overrides(config, ["fusion.calibration.select=rules"])
    assert resolve_fusion(by_rules)[0]["fusion"]["intent_values"] == "rudder"
    explicit = apply_overrides(
        config, ["fusion.t_task=0.1", "fusion.t_min=0.1", "fusion.t_max=1", "fusion.eta=0", "fusion.slope=1"]
    )
    resolved, sources = resolve_fusion(explicit)
    assert resolved["fusion"]["intent_values"] == "rudder" and "intent_values" not in sources["settings"]
    first_order = apply_overrides(config, ["fusion.calibration.adherence_estimator=first_order"])
    payload = calibrate_run(first_order)
    assert "intent_values" not in payload["inputs"] and {c["intent_values"] for c in payload["selection"]["front"]} == {
        None
    }
    assert resolve_fusion(first_order)[0]["fusion"]["intent_values"] == "rudder"


def test_the_fallback_keeps_the_fronts_first_intent_values():
    """Where no candidate keeps the budget, the cautious setting of the first source (the trained model's values)."""
    from torchrl_fusion.calibration import CandidatePrediction, choose_by_prediction

    def candidate(source, intent_decides, kept):
        quantiles = {"intent_decides": intent_decides, "task_decides": 0.75}
        return CandidatePrediction({}, quantiles, 0.0, 0.0, kept, (kept - 0.2, kept), 1.0, (0.9, 1.1), source)

    front = [candidate("rudder", 0.75, 0.9), candidate("task_continuation", 0.5, 0.9), candidate("rudder", 0.9, 0.9)]
    chosen, within = choose_by_prediction(front)
    assert not within and chosen is front[0]
