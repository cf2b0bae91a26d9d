import pytest
import torch
from tensordict import TensorDict

from torchrl_fusion.envs import HIGHWAY_LANES
from torchrl_fusion.feedback import EpisodeScoreWish, FeedbackNoise, SignalWish, SimulatedHuman, WishTerm, snippets


def episodes(desired, undesired, speed=None, lengths=None):
    """Hand-built [B, T] episodes from per-step 0/1 lists (all of the same padded length)."""
    d = torch.tensor(desired, dtype=torch.bool).unsqueeze(-1)
    u = torch.tensor(undesired, dtype=torch.bool).unsqueeze(-1)
    batch, horizon = d.shape[:2]
    nxt = {"in_desired": d, "in_undesired": u}
    if speed is not None:
        nxt["speed"] = torch.tensor(speed, dtype=torch.float32)
    data = {"next": nxt}
    if lengths is not None:
        data["mask"] = torch.arange(horizon).expand(batch, horizon) < torch.tensor(lengths).unsqueeze(-1)
    return TensorDict(data, batch_size=[batch, horizon])


# Episode 0: 3 desired steps, 1 undesired step; episode 1: 0 desired, 2 undesired; 8 steps each.
DESIRED = [[1, 1, 1, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, 0, 0, 0]]
UNDESIRED = [[0, 0, 0, 0, 1, 0, 0, 0], [1, 1, 0, 0, 0, 0, 0, 0]]


@pytest.mark.parametrize(
    "mode, graded, binary",
    [
        ("preference", [3.0, 0.0], [1.0, 0.0]),  # 3 >= 0.25 · 8 = 2
        ("avoidance", [-1.0, -2.0], [0.0, -1.0]),  # |−1| < 2, |−2| >= 2
        ("mixed", [2.0, -2.0], [1.0, -1.0]),
    ],
)
def test_scores_for_every_mode(mode, graded, binary):
    data = episodes(DESIRED, UNDESIRED)
    score, labelled = SimulatedHuman(mode).score(data)
    assert score.tolist() == graded and labelled.all()
    assert SimulatedHuman(mode, feedback="binary").score(data)[0].tolist() == binary


def test_padding_is_not_scored():
    data = episodes(DESIRED, UNDESIRED, lengths=[2, 8])
    assert SimulatedHuman("preference").score(data)[0].tolist() == [2.0, 0.0]
    # Binary threshold uses each episode's own length: 2 >= 0.25 · 2.
    assert SimulatedHuman("preference", feedback="binary").score(data)[0].tolist() == [1.0, 0.0]


def test_highway_conflict_variant():
    speed = [[20, 26, 30, 24, 25, 26, 10, 10], [30] * 8]
    data = episodes(DESIRED, UNDESIRED, speed=speed)
    human = SimulatedHuman(
        [
            {"signal": "in_desired", "weight": 1.0},
            {"signal": "speed", "above": HIGHWAY_LANES.speed_limit, "weight": -1.0},
        ]
    )
    # Episode 0: +3 desired, −3 steps above 25; episode 1: −8.
    assert human.score(data)[0].tolist() == [0.0, -8.0]


def test_snippets_are_scored_on_their_own_steps():
    horizon = 120
    desired = torch.zeros(2, horizon, dtype=torch.long)
    desired[:, :60] = 1
    data = episodes(desired.tolist(), torch.zeros(2, horizon, dtype=torch.long).tolist(), lengths=[120, 30])
    data["t"] = torch.arange(horizon).expand(2, horizon)
    windows = snippets(data, 50, generator=torch.Generator().manual_seed(0))
    assert windows.shape == (2, 50)
    start = windows["snippet_start"][0, 0].item()
    assert 0 <= start <= 70
    torch.testing.assert_close(windows["t"][0], torch.arange(start, start + 50))
    assert windows["mask"][1].sum() == 30  # a short episode stays whole
    score, _ = SimulatedHuman("preference").score(windows)
    assert score[0].item() == max(0, min(60, start + 50) - start)
    assert score[1].item() == 30


def test_noise_is_off_by_default_and_seeded_when_on():
    data = episodes(DESIRED * 500, UNDESIRED * 500)
    clean, labelled = SimulatedHuman("mixed").score(data)
    assert labelled.all()
    noisy = SimulatedHuman("mixed", noise=FeedbackNoise(score_std=1.0, skip_probability=0.2))
    a, kept = noisy.score(data, generator=torch.Generator().manual_seed(0))
    b, _ = noisy.score(data, generator=torch.Generator().manual_seed(0))
    torch.testing.assert_close(a, b, equal_nan=True)
    assert 0.75 < kept.float().mean() < 0.85 and torch.isnan(a[~kept]).all()
    assert 0.8 < (a[kept] - clean[kept]).std() < 1.2
    flips = SimulatedHuman("preference", feedback="binary", noise=FeedbackNoise(flip_probability=1.0))
    assert flips.score(episodes(DESIRED, UNDESIRED))[0].tolist() == [0.0, 1.0]


def test_bad_input():
    with pytest.raises(ValueError, match="unknown wish .prefer."):
        SimulatedHuman("prefer")
    with pytest.raises(ValueError, match="unknown feedback type"):
        SimulatedHuman("mixed", feedback="ternary")
    with pytest.raises(ValueError, match="flip_probability"):
        FeedbackNoise(flip_probability=1.5)
    with pytest.raises(KeyError, match="'in_undesired'"):
        SimulatedHuman("avoidance").score(episodes(DESIRED, UNDESIRED).exclude(("next", "in_undesired")))


def test_any_signals_and_an_episode_scoring_function():
    data = episodes(DESIRED, UNDESIRED, speed=[[20, 26, 30, 24, 25, 26, 10, 10], [30] * 8])
    # Floats, thresholds and booleans in one wish: 0.5 · speed summed, minus 2 per desired step.
    wish = SignalWish([WishTerm("speed", 0.5), WishTerm("in_desired", -2.0)])
    assert SimulatedHuman(wish).score(data)[0].tolist() == [0.5 * 171 - 6.0, 0.5 * 240]
    assert SimulatedHuman(wish, feedback="binary").score(data)[0].tolist() == [1.0, 1.0]
    fast = EpisodeScoreWish(lambda ep, valid: (ep["next", "speed"] > 25).float().mul(valid).sum(-1))
    assert SimulatedHuman(fast).score(data)[0].tolist() == [3.0, 8.0]
    # An avoidance-like wish (all terms negative) labels −1 / 0 in binary feedback.
    assert SignalWish({"in_undesired": -1.0, "speed": -0.1}).sign == -1.0
    with pytest.raises(ValueError, match="one score per episode"):
        SimulatedHuman(EpisodeScoreWish(lambda ep, valid: torch.zeros(3))).score(data)
    with pytest.raises(ValueError, match="must be finite"):
        SimulatedHuman(EpisodeScoreWish(lambda ep, valid: torch.tensor([1.0, float("inf")]))).score(data)
    with pytest.raises(ValueError, match="'above' or 'below'"):
        WishTerm("speed", 1.0, above=1.0, below=2.0)
