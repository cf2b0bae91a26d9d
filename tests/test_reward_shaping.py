"""PotentialShaping: the shaped discounted return differs from the true one by −Φ(s_0) only (policy invariance)."""
import pytest
import torch
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, ReplayBuffer

from torchrl_fusion.envs import PongEnv
from torchrl_fusion.envs.pong import ball_tracking_potential
from torchrl_fusion.transforms import PotentialShaping


def _episode(steps: int, terminated_at_end: bool, seed: int = 0) -> TensorDict:
    generator = torch.Generator().manual_seed(seed)
    observations = torch.randn(steps + 1, 3, generator=generator)
    terminated = torch.zeros(steps, 1, dtype=torch.bool)
    terminated[-1] = terminated_at_end
    return TensorDict({"observation": observations[:-1],
                       "next": {"observation": observations[1:], "reward": torch.randn(steps, 1, generator=generator),
                                "terminated": terminated}}, [steps])


@pytest.mark.parametrize("gamma", [0.9, 1.0])
def test_shaped_return_differs_by_the_start_potential_only(gamma):
    potential = lambda obs: obs.pow(2).sum(-1)  # noqa: E731
    episode = _episode(12, terminated_at_end=True)
    shaped = PotentialShaping(potential, gamma=gamma, scale=0.5)(episode.clone())
    discounts = gamma ** torch.arange(12.0)
    true_return = (discounts * episode["next", "reward"].squeeze(-1)).sum()
    shaped_return = (discounts * shaped["next", "reward"].squeeze(-1)).sum()
    torch.testing.assert_close(shaped_return, true_return - 0.5 * potential(episode["observation"][0]))


def test_truncated_step_keeps_the_next_potential():
    episode = _episode(1, terminated_at_end=False)
    potential = lambda obs: obs.sum(-1, keepdim=True)  # noqa: E731 (the [*B, 1] form is accepted too)
    shaped = PotentialShaping(potential, gamma=0.5)(episode.clone())
    expected = episode["next", "reward"] + 0.5 * potential(episode["next", "observation"]) - potential(episode["observation"])
    torch.testing.assert_close(shaped["next", "reward"], expected)


def test_replay_buffer_shapes_samples_not_the_storage():
    step = _episode(1, terminated_at_end=True)
    shaping = PotentialShaping(lambda o: o[..., 0], gamma=0.9)
    replay = ReplayBuffer(storage=LazyTensorStorage(1), batch_size=4, transform=shaping)
    replay.extend(step)
    expected = shaping(step.clone())["next", "reward"].expand(4, 1)
    torch.testing.assert_close(replay.sample()["next", "reward"], expected)
    assert torch.equal(replay.storage[:]["next", "reward"], step["next", "reward"])  # stored data unshaped


def test_bad_potential_and_gamma_are_named():
    with pytest.raises(ValueError, match="gamma"):
        PotentialShaping(lambda o: o, gamma=0.0)
    with pytest.raises(TypeError, match="callable"):
        PotentialShaping("not a function", gamma=0.9)
    with pytest.raises(ValueError, match="potential returned shape"):
        PotentialShaping(lambda o: o, gamma=0.9)(_episode(3, terminated_at_end=True))


def test_pong_tracking_potential_prefers_the_paddle_level_with_the_ball():
    env = PongEnv(batch_size=[2], seed=0)
    observation = env.reset()["observation"].clone()
    level = observation.clone()
    level[:, 0] = level[:, 4]
    assert (ball_tracking_potential(level) == 0).all()
    observation[:, 0] = observation[:, 4] + 10
    assert (ball_tracking_potential(observation) < 0).all()
