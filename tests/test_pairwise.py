"""Pairwise feedback: the Bradley-Terry loss against a hand computation, the simulated user's answers and noise
rates, and the intent stage learning from pairs through calibration and evaluation."""

import json
import math

import pytest
import torch
from tensordict import TensorDict
from test_user_env import TINY
from torch import nn

from torchrl_fusion.data import read_pair_file
from torchrl_fusion.feedback import FeedbackNoise, SimulatedHuman
from torchrl_fusion.objectives import BradleyTerryLoss
from torchrl_fusion.pipeline import load_config, run_pipeline
from torchrl_fusion.pipeline.config import ConfigError


class Echo(nn.Module):
    """A stand-in intent model: its prediction at every step is the step's first observation feature; its look-ahead
    head predicts 0."""

    def forward(self, tensordict):
        value = tensordict["observation"][..., :1]
        tensordict.set("intent_value", value)
        tensordict.set("intent_value_lookahead", torch.zeros_like(value))
        return tensordict


def _pairs(first_values, second_values, preference, steps=3):
    observation = torch.tensor([first_values, second_values]).T  # [P, 2]
    observation = observation[:, :, None, None].expand(len(preference), 2, steps, 1)
    preference = torch.tensor(preference)
    return TensorDict(
        {
            "observation": observation.clone(),
            "mask": torch.ones(len(preference), 2, steps, dtype=torch.bool),
            "preference": torch.stack([preference, 1 - preference], -1)[..., None].expand(-1, -1, steps).clone(),
        },
        [len(preference), 2, steps],
    )


def test_bradley_terry_loss_matches_a_hand_computation():
    loss = BradleyTerryLoss(Echo(), delta=1)
    # Pair 0: A predicts 2, B 0.5, the user prefers A. Pair 1: A 0, B 1, the user finds them equal.
    out = loss(_pairs([2.0, 0.0], [0.5, 1.0], [1.0, 0.5]))
    softplus = lambda x: math.log1p(math.exp(x))  # noqa: E731  (−log σ(x) = softplus(−x))
    expected_main = (softplus(-1.5) + 0.5 * softplus(1.0) + 0.5 * softplus(-1.0)) / 2
    assert out["loss_main"].item() == pytest.approx(expected_main, rel=1e-6)
    assert out["loss_continuous"].item() == pytest.approx(0.0, abs=1e-7)  # constant predictions: no credit error
    assert out["loss_lookahead"].item() == pytest.approx(0.1 * (4 + 0.25 + 0 + 1) / 4, rel=1e-6)
    assert out["loss_anchor"].item() == pytest.approx(0.01 * (4 + 0.25 + 0 + 1) / 4, rel=1e-6)
    assert out["pair_accuracy"].item() == 1.0 and out["preference_mean"].item() == 0.75


def test_bradley_terry_loss_refuses_what_is_not_pairs():
    loss = BradleyTerryLoss(Echo())
    with pytest.raises(ValueError, match=r"expects a \[B, 2, T\] tensordict"):
        loss(_pairs([1.0], [0.0], [1.0]).reshape(2, 3))
    bad = _pairs([1.0], [0.0], [1.0])
    bad["preference"][:, 1] = 0.7
    with pytest.raises(ValueError, match="must add up to 1"):
        loss(bad)


def _episodes(desired_steps, length=4):
    desired = torch.arange(length).unsqueeze(0) < torch.tensor(desired_steps).unsqueeze(-1)
    n = len(desired_steps)
    return TensorDict(
        {"next": {"in_desired": desired.unsqueeze(-1)}, "mask": torch.ones(n, length, dtype=torch.bool)}, [n, length]
    )


def test_the_simulated_user_prefers_the_higher_score_and_its_noise_keeps_its_rates():
    human = SimulatedHuman("preference", feedback="pairwise")
    answer, answered = human.compare(_episodes([3, 1, 2]), _episodes([1, 3, 2]))
    assert answer.tolist() == [1.0, 0.0, 0.5] and answered.all()
    with pytest.raises(ValueError, match="call compare"):
        human.score(_episodes([1]))
    n = 20_000
    first, second = _episodes([3] * n), _episodes([0] * n)
    noisy = SimulatedHuman(
        "preference", feedback="pairwise", noise=FeedbackNoise(flip_probability=0.2, skip_probability=0.1)
    )
    answer, answered = noisy.compare(first, second, torch.Generator().manual_seed(0))
    assert answered.float().mean().item() == pytest.approx(0.9, abs=0.01)
    assert (answer[answered] == 0).float().mean().item() == pytest.approx(0.2, abs=0.01)


def test_pairwise_feedback_runs_the_pipeline_and_is_refused_with_scores(tmp_path):
    # The user-env tests' tiny scale, every fusion setting left to the calibration (which reads the pairs' win rates).
    tiny = [o for o in TINY if not o.startswith(("fusion.t_", "intent.episodes="))]
    overrides = [
        f"run.dir={tmp_path}",
        *tiny,
        "intent.feedback=pairwise",
        "intent.episodes=30",
        "intent.pairs=40",
        "evaluate.methods=[dqn,rudder,dynamic]",
    ]
    summary = run_pipeline(load_config("config", overrides), log=lambda *_: None)
    assert summary["train_intent"]["pairs"] == 40 and 0 < summary["train_intent"]["labelled_episodes"] <= 30
    results = json.loads((tmp_path / "evaluation" / "results.json").read_text())
    assert set(results["results"]) == {"dqn", "rudder", "dynamic"}
    assert results["fusion_sources"]["t_min"] == "calibrated"  # the calibration read the pairs' win rates


def test_a_users_comparison_file_is_read_checked_and_named_when_wrong(tmp_path):
    (tmp_path / "pairs.csv").write_text("first,second,preference,annotator\n3,7,1,ada\n7,3,0.5,bob\n")
    assert read_pair_file(tmp_path / "pairs.csv") == [(3, 7, 1.0), (7, 3, 0.5)]  # other named columns are ignored
    (tmp_path / "pairs.json").write_text(json.dumps([{"first": 1, "second": 2, "preference": 0}]))
    assert read_pair_file(tmp_path / "pairs.json") == [(1, 2, 0.0)]
    for name, text, message in [
        ("self.csv", "first,second,preference\n4,4,1\n", "row 1: compares episode 4 with itself"),
        ("range.csv", "first,second,preference\n1,2,1.5\n", r"row 1: the preference must lie in \[0, 1\]"),
        ("short.csv", "first,second,preference\n1,2\n", "row 1: expected the fields first, second, preference"),
        ("header.csv", "a,b,preference\n1,2,1\n", "must name the columns first, second, preference"),
        (
            "text.json",
            '[{"first": 1, "second": 2, "preference": "1"}]',
            "entry 0 'preference': the score must be a number",
        ),
        (
            "id.json",
            '[{"first": 1.5, "second": 2, "preference": 1}]',
            "entry 0 'first': the episode id must be an integer",
        ),
        ("object.json", '{"1": 0.5}', "expected a JSON list of {first, second, preference}"),
        ("nan.json", '[{"first": 1, "second": 2, "preference": NaN}]', "preference"),
    ]:
        (tmp_path / name).write_text(text)
        with pytest.raises(ValueError, match=message):
            read_pair_file(tmp_path / name)
    with pytest.raises(FileNotFoundError, match="missing.json"):
        read_pair_file(tmp_path / "missing.json")


def test_a_comparison_file_needs_pairwise_feedback_and_episodes_the_storage_holds(tmp_path):
    with pytest.raises(ConfigError, match="intent.pair_file = pairs.json holds comparisons: it needs intent.feedback"):
        load_config("config", ["intent.pair_file=pairs.json"])
    with pytest.raises(ConfigError, match="give intent.pair_file"):
        load_config("config", ["intent.feedback=pairwise", "intent.score_file=scores.csv"])
    from torchrl_fusion.data import TrajectoryStorage
    from torchrl_fusion.envs import GridNavigationEnv
    from torchrl_fusion.pipeline.intent import label_pairs

    storage = TrajectoryStorage(1_000, tmp_path / "trajectories")
    for seed in range(3):
        storage.extend(GridNavigationEnv(start=None, target=(0, 9), seed=seed).rollout(25))
    pairs = tmp_path / "pairs.json"
    pairs.write_text(
        json.dumps([{"first": 0, "second": 2, "preference": 1}, {"first": 2, "second": 9, "preference": 0}])
    )
    config = load_config("config", ["intent.feedback=pairwise", f"intent.pair_file={pairs}"])
    with pytest.raises(
        ValueError, match=r"pairs.json: compares episodes \[9\] that the trajectory storage does not hold"
    ):
        label_pairs(config, storage, torch.Generator())
    pairs.write_text(
        json.dumps([{"first": 0, "second": 2, "preference": 1}, {"first": 2, "second": 1, "preference": 0.5}])
    )
    episodes, answered = label_pairs(config, storage, torch.Generator())
    assert episodes["episode_id"][:, 0].tolist() == [0, 1, 2] and episodes["score"][:, 0].tolist() == [1.0, 0.5, 0.25]
    assert answered["episode_id"][:, :, 0].tolist() == [[0, 2], [2, 1]]
    assert answered["preference"][:, :, 0].tolist() == [[1.0, 0.0], [0.5, 0.5]]


def test_the_simulated_users_noise_is_a_setting_checked_like_the_others():
    from torchrl_fusion.pipeline.wishes import make_simulated_human

    config = load_config("config", ["intent.feedback=binary", "intent.noise={flip_probability: 0.2}"])
    assert make_simulated_human(config).noise == FeedbackNoise(flip_probability=0.2)
    assert make_simulated_human(load_config("config")).noise == FeedbackNoise()  # null: a noise-free user
    with pytest.raises(ConfigError, match="flip_probability must lie in"):
        load_config("config", ["intent.noise={flip_probability: 1.5}"])
    with pytest.raises(ConfigError, match="intent.noise"):
        load_config("config", ["intent.noise={flips: 0.2}"])
