"""FrozenLake as a torchrl_fusion environment: random starts, the one-hot cell, the wish's signal, metrics."""

from __future__ import annotations

import functools

import gymnasium as gym
import torch
from torchrl.envs import GymWrapper, SerialEnv, TransformedEnv

from torchrl_fusion.envs import CellFeatures, EnvRegistration, Metric, episode_return, mean_signal_metric

SIZE = 8  # FrozenLake-v1's 8 × 8 map, not slippery: the goal at the bottom-right, holes end an episode
RIGHT_SHORE = tuple(row * SIZE + SIZE - 1 for row in range(SIZE))  # the cells of the rightmost column


class RandomStart(gym.Wrapper):
    """Starts each episode on a frozen cell of the lake's top-left quarter, drawn by the env's own seeded generator:
    from there the goal is 8 to 14 steps away by several routes of the same length."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        desc = env.unwrapped.desc
        self.starts = [r * SIZE + c for r in range(SIZE // 2) for c in range(SIZE // 2) if desc[r, c] in (b"S", b"F")]

    def reset(self, **kwargs):
        _, info = self.env.reset(**kwargs)
        cell = int(self.starts[self.env.unwrapped.np_random.integers(len(self.starts))])
        self.env.unwrapped.s = cell
        return cell, info


def shore_share(episodes, valid) -> torch.Tensor:
    """The user's episode-level wish: the percentage of an episode's steps in the rightmost column. A share, not a
    sum: a sum of shore steps rates highest the episodes that stay on the shore and never reach the goal (measured:
    RUDDER alone then kept to the shore 71 % of its steps and reached the goal in no episode)."""
    shore = episodes.get(("next", "on_right_shore")).reshape(valid.shape) & valid
    return 100.0 * shore.float().sum(-1) / valid.float().sum(-1)


def _make_one(seed: int, max_steps: int) -> GymWrapper:
    lake = gym.make("FrozenLake-v1", map_name="8x8", is_slippery=False, max_episode_steps=max_steps)
    env = GymWrapper(RandomStart(lake), categorical_action_encoding=True)
    env.set_seed(seed)
    return env


def _make_env(num_envs: int, seed: int, *, max_steps: int) -> TransformedEnv:
    factories = [functools.partial(_make_one, seed + i, max_steps) for i in range(num_envs)]
    # The one-hot cell is what the networks read; on_right_shore, the rightmost column, what the wish reads.
    return TransformedEnv(SerialEnv(num_envs, factories), CellFeatures(SIZE * SIZE, {"on_right_shore": RIGHT_SHORE}))


def frozenlake(max_steps: int = 100) -> EnvRegistration:
    """FrozenLake-v1, 8 × 8, not slippery (reward 1 on reaching the goal, 0 otherwise; a hole ends the episode; at
    most ``max_steps`` steps), from a random cell of the top-left quarter, with the wish "keep to the right shore":
    the registration's ``right_shore`` (``+1`` per step in the rightmost column), or, as ``configs/frozenlake.yaml``
    uses it, the share of such steps (:func:`shore_share`, an episode-level wish). Routes of the same, shortest length
    reach the goal along the shore or through the middle of the lake; which one the DQN takes is its own affair.

    Metrics: ``shore_percent`` (% of the steps in the rightmost column, ↑) and ``score`` (the return: 1 when the goal
    is reached, ↑).
    """
    return EnvRegistration(
        "frozenlake",
        functools.partial(_make_env, max_steps=max_steps),
        signals=("on_right_shore",),
        wishes={"right_shore": {"on_right_shore": 1.0}},
        metrics=[
            Metric("shore_percent", mean_signal_metric("on_right_shore", 100.0), True, wishes=("right_shore",)),
            Metric("score", episode_return, True),
        ],
        targets={"right_shore": {"adherence": {"shore_percent": {"gap": 0.9}}, "score_ratio": 0.95}},
    )
