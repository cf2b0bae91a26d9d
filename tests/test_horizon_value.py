"""Several policies evaluated jointly (fitted_policy_values), within a horizon or discounted, against the two-state
problem of test_policy_value whose values are known in closed form."""

import pytest
import torch
from tensordict import TensorDict

from torchrl_fusion.calibration import (
    IndependentMLPs,
    PolicyValueEstimate,
    RandomStepsToGo,
    fitted_policy_values,
    policy_value_ensemble,
)
from torchrl_fusion.testing.two_state import GAMMA
from torchrl_fusion.testing.two_state import two_state_episodes as _episodes
from torchrl_fusion.testing.two_state import two_state_policy as _policy
from torchrl_fusion.testing.two_state import two_state_value as _exact_v_s0

POLICIES = [(1.0, 1.0), (0.0, 0.5), (0.5, 1.0), (0.3, 0.6)]  # π(a0|s0), π(a0|s1)


def _exact_within(p: float, q: float, horizon: int) -> float:
    """V_H(s0), undiscounted, by backward induction: V_h(s0) = p V_{h−1}(s1) + (1 − p), V_h(s1) = 2q + (1 − q) V_{h−1}(s0)."""
    v0 = v1 = 0.0
    for _ in range(horizon):
        v0, v1 = p * v1 + (1 - p), 2 * q + (1 - q) * v0
    return v0


def _stacked(episodes) -> torch.Tensor:
    return torch.stack([_policy(episodes, p, q) for p, q in POLICIES])


FIT = {"updates": 1500, "batch_size": 64, "lr": 0.01, "target_update_interval": 10, "num_cells": 32}


def test_values_within_a_horizon_match_backward_induction_for_every_policy_at_once():
    episodes, action, valid = _episodes()
    values = fitted_policy_values(episodes, _stacked(episodes), action, valid, horizon=3, fits=2, **FIT)
    assert values.shape == (len(POLICIES), 2, 3)
    for (p, q), value in zip(POLICIES, values):
        assert value.mean().item() == pytest.approx(_exact_within(p, q, 3), abs=0.08)


def test_discounted_values_match_the_closed_form():
    episodes, action, valid = _episodes()
    values = fitted_policy_values(episodes, _stacked(episodes), action, valid, gamma=GAMMA, **FIT)
    for (p, q), value in zip(POLICIES, values):
        assert value.mean().item() == pytest.approx(_exact_v_s0(p, q), abs=0.08)


@pytest.mark.parametrize("share_policies", [False, True])
def test_several_rewards_in_one_fit_match_the_closed_form_of_each(share_policies):
    # The task reward and twice it, valued side by side (a head per reward), with a network per policy or one
    # network per fit holding every policy as a head: each head in its own reward's units.
    episodes, action, valid = _episodes()
    reward = episodes.get(("next", "reward")).reshape(episodes.shape)
    values = fitted_policy_values(
        episodes,
        _stacked(episodes),
        action,
        valid,
        gamma=GAMMA,
        reward=torch.stack([reward, 2 * reward]),
        share_policies=share_policies,
        fits=2,
        **FIT,
    )
    assert values.shape == (2, len(POLICIES), 2, 3)
    for (p, q), once, twice in zip(POLICIES, values[0], values[1]):
        assert once.mean().item() == pytest.approx(_exact_v_s0(p, q), abs=0.08)
        assert twice.mean().item() == pytest.approx(2 * _exact_v_s0(p, q), abs=0.16)


def test_the_fit_leaves_the_callers_rng_alone_and_is_reproducible():
    episodes, action, valid = _episodes()
    state = torch.get_rng_state()
    fit = {**FIT, "updates": 20}
    first = fitted_policy_values(episodes, _stacked(episodes), action, valid, horizon=3, seed=4, **fit)
    assert torch.equal(torch.get_rng_state(), state)
    assert torch.equal(
        first, fitted_policy_values(episodes, _stacked(episodes), action, valid, horizon=3, seed=4, **fit)
    )


def test_random_steps_to_go_count_down_and_end_at_the_last_step():
    sample = TensorDict({"next": {"terminated": torch.zeros(2000, 1, dtype=torch.bool)}}, [2000])
    torch.manual_seed(0)
    sample = RandomStepsToGo(4)(sample)
    left = (sample["steps_to_go"] * 4).round()
    assert set(left.unique().tolist()) == {1.0, 2.0, 3.0, 4.0}
    assert torch.allclose(sample["next", "steps_to_go"] * 4, left - 1)
    assert torch.equal(sample["next", "terminated"], left == 1)
    with pytest.raises(ValueError, match="horizon"):
        RandomStepsToGo(0)


def test_independent_members_share_no_parameter():
    nets = IndependentMLPs(3, 2, num_members=4, num_cells=8)
    x = torch.randn(5, 4, 3)
    nets(x)[:, 1].sum().backward()
    for weight in nets.weights:
        assert weight.grad[1].abs().sum() > 0
        assert weight.grad[[0, 2, 3]].abs().sum() == 0
    with pytest.raises(ValueError, match=r"\[\*B, 4, 3\]"):
        nets(torch.randn(5, 3, 3))
    module = policy_value_ensemble(["observation"], 3, 2, 4, horizon=10)
    assert module.in_keys == ["observation", "steps_to_go"]


def test_bad_input_is_named():
    episodes, action, valid = _episodes()
    policies = _stacked(episodes)
    with pytest.raises(ValueError, match=r"\[P, K, T, n\]"):
        fitted_policy_values(episodes, policies[0], action, valid, horizon=3)
    with pytest.raises(ValueError, match="gamma must be < 1"):
        fitted_policy_values(episodes, policies, action, valid)
    with pytest.raises(ValueError, match="fits"):
        fitted_policy_values(episodes, policies, action, valid, horizon=3, fits=0)
    with pytest.raises(KeyError, match="stored episodes have no .*state"):
        fitted_policy_values(episodes, policies, action, valid, horizon=3, observation_keys=["state"])


def test_image_and_integer_observations_are_flattened_to_floats():
    episodes, action, valid = _episodes()
    frames = episodes.clone()
    for key in ("observation", ("next", "observation")):
        frames.set(key, (frames.get(key) * 255).to(torch.uint8).reshape(3, 3, 1, 2, 1))
    values = fitted_policy_values(frames, _stacked(episodes), action, valid, horizon=3, updates=5)
    assert values.shape == (len(POLICIES), 1, 3) and torch.isfinite(values).all()


def test_estimates_over_several_fits_widen_the_interval():
    one = PolicyValueEstimate(candidate=torch.tensor([[1.0, 1.0, 1.0]]), reference=torch.tensor([[2.0, 2.0, 2.0]]))
    assert one.retention_interval() == pytest.approx((0.5, 0.5))
    spread = PolicyValueEstimate(
        candidate=torch.tensor([[0.8, 0.8, 0.8], [1.2, 1.2, 1.2]]), reference=torch.full((2, 3), 2.0)
    )
    assert spread.retention() == pytest.approx(0.5)
    low, high = spread.retention_interval()
    assert low < 0.5 < high  # the fits disagree: the interval says so
    with pytest.raises(ValueError, match=r"\[M, K\]"):
        PolicyValueEstimate(candidate=torch.ones(2, 3), reference=torch.ones(3))
