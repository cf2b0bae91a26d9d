"""Several policies valued in closed form (linear_policy_values: LSTD-Q on random features), against the two-state
problem whose values are known exactly."""

import pytest
import torch

from torchrl_fusion.calibration import linear_policy_values, lstd_weights, random_relu_features
from torchrl_fusion.testing.two_state import GAMMA
from torchrl_fusion.testing.two_state import two_state_episodes as _episodes
from torchrl_fusion.testing.two_state import two_state_policy as _policy
from torchrl_fusion.testing.two_state import two_state_value as _exact_v_s0

POLICIES = [(1.0, 1.0), (0.0, 0.5), (0.5, 1.0), (0.3, 0.6)]  # π(a0|s0), π(a0|s1)


def _stacked(episodes) -> torch.Tensor:
    return torch.stack([_policy(episodes, p, q) for p, q in POLICIES])


def test_every_policy_and_reward_is_the_closed_form():
    # One-hot states: the features' linear terms and constant span every function of the state, so LSTD is exact.
    episodes, action, valid = _episodes()
    reward = episodes.get(("next", "reward")).reshape(episodes.shape)
    values = linear_policy_values(
        episodes, _stacked(episodes), action, valid, gamma=GAMMA, reward=torch.stack([reward, -3 * reward]),
        num_features=16, ridge=1e-9, fits=2,
    )  # fmt: skip
    assert values.shape == (2, len(POLICIES), 2, 3)
    for (p, q), once, scaled in zip(POLICIES, values[0], values[1]):
        assert once.mean().item() == pytest.approx(_exact_v_s0(p, q), abs=1e-4)
        assert scaled.mean().item() == pytest.approx(-3 * _exact_v_s0(p, q), abs=1e-4)
    single = linear_policy_values(episodes, _stacked(episodes), action, valid, gamma=GAMMA, num_features=16)
    assert single.shape == (len(POLICIES), 3, 3)


def test_lstd_sums_the_bootstrap_over_the_next_actions_a_policy_takes():
    # One transition s -> s' with a stochastic next policy, one feature per state: θ solves
    # θ_a(s) − γ Σ_a' π(a') θ_a'(s') = r, with s' never a start of its own (only the ridge holds θ(s') at 0).
    x, x_next = torch.tensor([[1.0, 0.0]]), torch.tensor([[0.0, 1.0]])
    theta = lstd_weights(
        x, x_next, torch.tensor([0]), torch.tensor([[[0.25, 0.75]]]), torch.tensor([[2.0]]),
        gamma=0.5, continues=torch.tensor([True]), ridge=1e-9,
    )  # fmt: skip
    assert theta.shape == (1, 1, 2, 2)
    assert theta[0, 0, 0, 0].item() == pytest.approx(2.0, abs=1e-5)


def test_each_policys_system_is_its_own_lstd_system_whatever_the_others_take():
    # lstd_weights builds each policy's bootstrap term from another's (where the two differ); every policy's θ must be
    # the solution of its own LSTD system written out in full: greedy policies that mostly agree, one that differs
    # everywhere, a stochastic one and one with no bootstrap at all.
    generator = torch.Generator().manual_seed(0)
    num, n, d, gamma, ridge = 300, 3, 5, 0.9, 1e-3
    x, x_next = torch.randn(num, d, generator=generator), torch.randn(num, d, generator=generator)
    actions = torch.randint(n, (num,), generator=generator)
    continues = torch.rand(num, generator=generator) > 0.1
    base = torch.randint(n, (num,), generator=generator)
    greedy = []
    for flip in (0.0, 0.05, 0.3, 1.0):
        chosen = torch.where(torch.rand(num, generator=generator) < flip, (base + 1) % n, base)
        greedy.append(torch.nn.functional.one_hot(chosen, n).double())
    stochastic = torch.softmax(torch.randn(num, n, generator=generator), -1).double()
    following = torch.stack([*greedy, stochastic, torch.zeros(num, n, dtype=torch.float64)])
    rewards = torch.randn(2, num, generator=generator)
    theta = lstd_weights(x, x_next, actions, following, rewards, gamma=gamma, continues=continues, ridge=ridge)
    psi = (torch.nn.functional.one_hot(actions, n).double().unsqueeze(-1) * x.double().unsqueeze(1)).reshape(num, -1)
    for policy, solved in zip(following, theta):
        psi_next = (policy.unsqueeze(-1) * x_next.double().unsqueeze(1)).reshape(num, -1)
        matrix = psi.T @ (psi - gamma * continues.double().unsqueeze(-1) * psi_next)
        lam = ridge * float(x.double().square().sum(-1).mean())
        exact = torch.linalg.solve(matrix + lam * torch.eye(n * d, dtype=torch.float64), psi.T @ rewards.double().T)
        torch.testing.assert_close(solved.reshape(2, -1), exact.T, rtol=1e-9, atol=1e-9)


def test_the_draws_are_seeded_and_leave_the_callers_rng_alone():
    episodes, action, valid = _episodes()
    state = torch.get_rng_state()
    first = linear_policy_values(episodes, _stacked(episodes), action, valid, gamma=GAMMA, seed=3, num_features=8)
    assert torch.equal(torch.get_rng_state(), state)
    again = linear_policy_values(episodes, _stacked(episodes), action, valid, gamma=GAMMA, seed=3, num_features=8)
    assert torch.equal(first, again)
    features = random_relu_features(torch.randn(5, 3), 4, generator=torch.Generator().manual_seed(0))
    assert features.shape == (5, 4 + 3 + 1) and torch.equal(features[:, -1], torch.ones(5))


def test_bad_input_is_named():
    episodes, action, valid = _episodes()
    policies = _stacked(episodes)
    with pytest.raises(ValueError, match="gamma must lie in"):
        linear_policy_values(episodes, policies, action, valid, gamma=1.0)
    with pytest.raises(ValueError, match="fits"):
        linear_policy_values(episodes, policies, action, valid, gamma=GAMMA, fits=0)
    with pytest.raises(ValueError, match="policies must be"):
        linear_policy_values(episodes, policies[0], action, valid, gamma=GAMMA)
    with pytest.raises(ValueError, match="num_features"):
        linear_policy_values(episodes, policies, action, valid, gamma=GAMMA, num_features=0)
    with pytest.raises(ValueError, match="ridge"):
        linear_policy_values(episodes, policies, action, valid, gamma=GAMMA, ridge=0.0)
    with pytest.raises(KeyError, match="stored episodes have no .*state"):
        linear_policy_values(episodes, policies, action, valid, gamma=GAMMA, observation_keys=["state"])
