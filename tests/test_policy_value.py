"""Fitted Q evaluation (FittedQEvaluationLoss, fitted_policy_value) and the retention it predicts, against a two-state
problem whose Q^π is known in closed form."""

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule

from torchrl_fusion.calibration import (
    PolicyValueEstimate,
    fitted_policy_value,
    greedy_probabilities,
    least_squares_policy_value,
    predict_retention,
    replay_fused_log_prob,
)
from torchrl_fusion.objectives import FittedQEvaluationLoss
from torchrl_fusion.testing.two_state import (
    GAMMA,
    S0,
    S1,
    two_state_episodes,
    two_state_policy,
    two_state_table,
    two_state_value,
)

_episodes, _policy, _exact_v_s0, _table = two_state_episodes, two_state_policy, two_state_value, two_state_table


def test_loss_target_is_the_expected_sarsa_target_of_the_stored_policy():
    net = _table(torch.tensor([[1.0, 3.0], [5.0, 7.0]]))  # rows: states, columns: actions
    loss = FittedQEvaluationLoss(net, gamma=0.5)
    batch = TensorDict(
        {
            "observation": S0.expand(1, 2),
            "action": torch.tensor([1]),
            "next": {
                "observation": S1.expand(1, 2),
                "reward": torch.tensor([[1.0]]),
                "terminated": torch.tensor([[False]]),
                "target_policy": torch.tensor([[0.25, 0.75]]),
            },
        },
        [1],
    )
    # Q(s0, a1) = 3; target = 1 + 0.5 · (0.25 · 5 + 0.75 · 7) = 4.25; error 1.25.
    out = loss(batch)
    assert out["td_error"].item() == pytest.approx(1.25)
    assert out["loss_value"].item() == pytest.approx(1.25**2)
    batch.set(("next", "terminated"), torch.tensor([[True]]))
    assert loss(batch)["td_error"].item() == pytest.approx(2.0)  # no bootstrap: target 1


def test_loss_heads_learn_each_their_own_policy_and_reward():
    # Two heads per transition on the same table: head 0 under π = (0.25, 0.75) with reward 1, head 1 under
    # π = (1, 0) with reward 3 — each head's error is its own expected-SARSA target's.
    linear = torch.nn.Linear(2, 4, bias=False)
    with torch.no_grad():  # rows: states; both heads read the table [[1, 3], [5, 7]]
        linear.weight.copy_(torch.tensor([[1.0, 3.0, 1.0, 3.0], [5.0, 7.0, 5.0, 7.0]]).T)
    net = TensorDictModule(
        torch.nn.Sequential(linear, torch.nn.Unflatten(-1, (2, 2))), ["observation"], ["action_value"]
    )
    loss = FittedQEvaluationLoss(net, gamma=0.5)
    batch = TensorDict(
        {
            "observation": S0.expand(1, 2),
            "action": torch.tensor([1]),
            "next": {
                "observation": S1.expand(1, 2),
                "reward": torch.tensor([[1.0, 3.0]]),  # [*B, H]
                "terminated": torch.tensor([[False]]),  # broadcast over the heads
                "target_policy": torch.tensor([[[0.25, 0.75], [1.0, 0.0]]]),  # [*B, H, n]
            },
        },
        [1],
    )
    # Q(s0, a1) = 3; targets 1 + 0.5 · 6.5 = 4.25 and 3 + 0.5 · 5 = 5.5: errors 1.25 and 2.5.
    out = loss(batch)
    assert out["td_error"].item() == pytest.approx((1.25 + 2.5) / 2)
    assert out["loss_value"].item() == pytest.approx((1.25**2 + 2.5**2) / 2)
    batch.set(("next", "reward"), torch.ones(1, 3))
    with pytest.raises(ValueError, match="stored reward"):
        loss(batch)


def test_loss_names_bad_input():
    loss = FittedQEvaluationLoss(_table(), gamma=0.9)
    batch = TensorDict(
        {
            "observation": S0.expand(1, 2),
            "action": torch.tensor([[0.0, 1.0]]),
            "next": {
                "observation": S1.expand(1, 2),
                "reward": torch.zeros(1, 1),
                "terminated": torch.zeros(1, 1, dtype=torch.bool),
                "target_policy": torch.full((1, 2), 0.5),
            },
        },
        [1],
    )
    with pytest.raises(TypeError, match="as an index"):
        loss(batch)
    batch.set("action", torch.tensor([1]))
    batch.set(("next", "target_policy"), torch.full((1, 3), 1 / 3))
    with pytest.raises(ValueError, match="target policy"):
        loss(batch)
    with pytest.raises(ValueError, match="gamma"):
        FittedQEvaluationLoss(_table(), gamma=1.5)


@pytest.mark.parametrize("p, q", [(1.0, 1.0), (0.5, 1.0), (0.3, 0.6), (0.0, 0.2)])
def test_least_squares_policy_value_is_the_closed_form(p, q):
    """LSTD-Q on the tabular network's features (the one-hot state): the Bellman fixed point exactly."""
    episodes, action, valid = _episodes()
    policy = _policy(episodes, p, q)
    values = least_squares_policy_value(episodes, _table(), policy, action, valid, gamma=GAMMA, ridge=1e-9)
    assert values.shape == (3,)
    assert values == pytest.approx(torch.full((3,), _exact_v_s0(p, q)), abs=1e-4)


@pytest.mark.slow
@pytest.mark.parametrize("p, q", [(0.5, 1.0), (0.3, 0.6)])
def test_fitted_policy_value_matches_the_closed_form(p, q):
    episodes, action, valid = _episodes()
    policy = _policy(episodes, p, q)
    values, network = fitted_policy_value(
        episodes, _table(), policy, action, valid, gamma=GAMMA, updates=2000, lr=0.02, target_update_interval=10
    )
    assert values.shape == (3,)
    assert values.mean().item() == pytest.approx(_exact_v_s0(p, q), abs=0.04)
    with torch.no_grad():
        table = network.module.weight.T
    v0 = _exact_v_s0(p, q)
    v1 = 2 * q + (1 - q) * GAMMA * v0
    assert table[1, 1].item() == pytest.approx(GAMMA * v0, abs=0.06)  # Q(s1, a1) = γ V(s0)
    assert table[0, 0].item() == pytest.approx(GAMMA * v1, abs=0.06)  # Q(s0, a0) = γ V(s1)


@pytest.mark.parametrize("method", ["least_squares", "fitted"])
def test_predicted_retention_of_a_fusion_that_overturns_the_task(method):
    """The task's exact Q* prefers a0 in s0 (1.8 against 1); an intent that strongly prefers a1 there turns the greedy
    fused policy into "a1 in s0": V_f(s0) = 1 against V*(s0) = 1.8, retention 1 / 1.8."""
    episodes, action, valid = _episodes()
    q_star = torch.tensor([[GAMMA * 2.0, 1.0], [2.0, GAMMA * 1.8]])
    at_s0 = episodes.get("observation")[..., :1]
    q_task = at_s0 * q_star[0] + (1 - at_s0) * q_star[1]
    q_intent = at_s0 * torch.tensor([-1.0, 1.0]) + (1 - at_s0) * torch.tensor([0.0, 0.0])
    legal = torch.ones(3, 3, 2, dtype=torch.bool)
    log_prob, _ = replay_fused_log_prob(
        q_task.double(), q_intent.double(), legal, valid, action, t_task=1.0, t_min=0.1, t_max=0.1
    )
    fused = greedy_probabilities(log_prob, legal)
    assert torch.equal(fused[0, 0], torch.tensor([0.0, 1.0]))  # the intent decides in s0
    estimate = predict_retention(
        episodes,
        _table(q_star),
        log_prob.float(),
        q_task,
        legal,
        action,
        valid,
        gamma=GAMMA,
        method=method,
        **({"updates": 3000, "lr": 0.05, "target_update_interval": 10} if method == "fitted" else {"ridge": 1e-9}),
    )
    assert estimate.reference.mean().item() == pytest.approx(1.8, abs=0.02)
    assert estimate.candidate.mean().item() == pytest.approx(1.0, abs=0.02)
    assert estimate.retention() == pytest.approx(1.0 / 1.8, abs=0.02)
    low, high = estimate.retention_interval()
    assert low <= estimate.retention() <= high
    with pytest.raises(ValueError, match="reference"):
        predict_retention(
            episodes,
            _table(q_star),
            log_prob.float(),
            q_task,
            legal,
            action,
            valid,
            gamma=GAMMA,
            reference=torch.ones(5),
        )


def test_least_squares_needs_a_linear_output_layer():
    episodes, action, valid = _episodes()
    network = TensorDictModule(torch.nn.Identity(), ["observation"], ["action_value"])
    with pytest.raises(TypeError, match="last nn.Linear"):
        least_squares_policy_value(episodes, network, _policy(episodes, 1, 1), action, valid, gamma=GAMMA)
    with pytest.raises(ValueError, match="ridge"):
        least_squares_policy_value(episodes, _table(), _policy(episodes, 1, 1), action, valid, gamma=GAMMA, ridge=0)


def test_fitted_policy_value_names_bad_shapes_and_leaves_the_network_alone():
    episodes, action, valid = _episodes()
    network = _table(torch.ones(2, 2))
    with pytest.raises(ValueError, match="policy must be"):
        fitted_policy_value(episodes, network, torch.ones(3, 3), action, valid, gamma=GAMMA)
    with pytest.raises(ValueError, match="reward must be"):
        fitted_policy_value(
            episodes, network, _policy(episodes, 1, 1), action, valid, gamma=GAMMA, reward=torch.zeros(3)
        )
    state = torch.get_rng_state()
    fitted_policy_value(episodes, network, _policy(episodes, 1, 1), action, valid, gamma=GAMMA, updates=5)
    assert torch.equal(network.module.weight, torch.ones(2, 2))
    assert torch.equal(torch.get_rng_state(), state)  # the caller's global RNG is untouched


def test_estimate_retention_uses_the_shared_formula():
    estimate = PolicyValueEstimate(candidate=torch.tensor([-150.0, -150.0]), reference=torch.tensor([-100.0, -100.0]))
    assert estimate.retention() == pytest.approx(0.5)
    assert estimate.retention(floor=-200.0) == pytest.approx(0.5)
    assert estimate.retention_interval() == pytest.approx((0.5, 0.5))


def test_continuation_intent_values_are_r_prime_under_the_task_policy():
    """The intent prefers a0 in s1 and a1 in s0 (r' = ±1 in s0, ±0.5 in s1); the task's greedy policy takes a0 in both.
    Under that continuation: Q'(s1, a0) = 0.5 (it ends), Q'(s0, a1) = 1 (it ends), Q'(s0, a0) = −1 + γ · 0.5,
    Q'(s1, a1) = −0.5 + γ Q'(s0, a0) (back in s0, the task takes a0)."""
    from torchrl_fusion.calibration import ContinuationIntent, fit_continuation_intent

    episodes, _, _ = _episodes()
    q_star = torch.tensor([[GAMMA * 2.0, 1.0], [2.0, GAMMA * 1.8]])
    intent_table = _table(torch.tensor([[-1.0, 1.0], [0.5, -0.5]])).module
    intent = TensorDictModule(intent_table, ["observation"], ["intent_action_value"])
    module = fit_continuation_intent(
        episodes, _table(q_star), intent, gamma=GAMMA, updates=2000, lr=0.02, target_update_interval=10
    )
    assert isinstance(module, ContinuationIntent)
    with torch.no_grad():
        values = module(TensorDict({"observation": torch.stack([S0, S1])}, [2]))["intent_action_value"]
    q00 = -1 + GAMMA * 0.5
    expected = torch.tensor([[q00, 1.0], [0.5, -0.5 + GAMMA * q00]])
    assert values == pytest.approx(expected, abs=0.06)
    # The myopic preference in s0 (a1) stays; in s1 the continuation turns a1 from −0.5 to lower still.
    assert values[0].argmax() == 1 and values[1].argmax() == 0
