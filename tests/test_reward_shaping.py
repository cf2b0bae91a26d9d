"""RewardShaping shapes sampled transitions only; Pong's return bonus fires exactly on the agent's returns."""

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, ReplayBuffer

from torchrl_fusion.envs import PongEnv
from torchrl_fusion.envs.pong import paddle_return_bonus
from torchrl_fusion.pipeline import load_config
from torchrl_fusion.pipeline.factories import make_reward_shaping
from torchrl_fusion.transforms import RewardShaping


def _transitions(steps: int = 4) -> TensorDict:
    return TensorDict(
        {
            "observation": torch.randn(steps, 3),
            "next": {"observation": torch.randn(steps, 3), "reward": torch.randn(steps, 1)},
        },
        [steps],
    )


def test_shaping_adds_the_scaled_term_in_either_shape():
    batch = _transitions()
    for term in (lambda td: td["next", "observation"][..., 0], lambda td: td["next", "observation"][..., :1]):
        shaped = RewardShaping(term, scale=0.5)(batch.clone())
        torch.testing.assert_close(
            shaped["next", "reward"], batch["next", "reward"] + 0.5 * batch["next", "observation"][..., :1]
        )


def test_replay_buffer_shapes_samples_not_the_storage():
    step = _transitions(1)
    replay = ReplayBuffer(
        storage=LazyTensorStorage(1), batch_size=3, transform=RewardShaping(lambda td: torch.ones(td.shape))
    )
    replay.extend(step)
    torch.testing.assert_close(replay.sample()["next", "reward"], (step["next", "reward"] + 1).expand(3, 1))
    assert torch.equal(replay.storage[:]["next", "reward"], step["next", "reward"])  # the stored reward is the env's


def test_bad_terms_and_configs_are_named():
    with pytest.raises(TypeError, match="callable"):
        RewardShaping("not a function")
    with pytest.raises(ValueError, match=r"term returned shape \[4, 3\]"):
        RewardShaping(lambda td: td["observation"])(_transitions())
    with pytest.raises(ValueError, match="task.shaping must be null or a node with a _target_"):
        make_reward_shaping(load_config("config", ["env=pong", "task.shaping=5"]))
    with pytest.raises(ValueError, match="task.shaping: cannot import 'nope.Nope': .*No module named 'nope'"):
        make_reward_shaping(load_config("config", ["env=pong", "task.shaping._target_=nope.Nope"]))
    shaping = make_reward_shaping(load_config("config", ["env=pong"]), weight=0.5)  # MORL's α·r_env part
    assert isinstance(shaping, RewardShaping) and shaping.scale == pytest.approx(0.05)


def test_pong_return_bonus_fires_on_returns_only():
    """Over 300 steps of 64 games with a ball-following paddle: one bonus per return (vx turning positive), no other."""
    env = PongEnv(batch_size=[64], seed=0)
    td = env.reset()
    bonus, returns = 0.0, 0
    for _ in range(300):
        observation = td["observation"]
        td["action"] = torch.where(observation[:, 4] < observation[:, 0], 0, 1)  # towards the ball's y
        before = env.state["ball_vx"].clone()
        td = env.step(td)
        returns += int(((before < 0) & (env.state["ball_vx"] > 0)).sum())
        bonus += float(paddle_return_bonus(td).sum())
        td = td["next"]
        if td["done"].any():
            td = env.reset(td.set("_reset", td["done"].clone()))
    assert returns > 0 and bonus == returns
