"""Acrobot as a torchrl_fusion environment: the env factory, an action-derived signal, metrics and the target."""

from __future__ import annotations

import functools

import torch
from torchrl.data import Categorical
from torchrl.envs import GymEnv, SerialEnv, TransformedEnv
from torchrl.envs.transforms import Transform

from torchrl_fusion.envs import EnvRegistration, Metric, episode_return, mean_signal_metric

ZERO_TORQUE = 1  # Acrobot-v1's actions: torque −1, 0, +1


class TorqueUse(Transform):
    """Records, with every step, the signal the user's wish reads: ``no_torque``, whether the action just taken
    applied no torque. A signal of the *action*, so it is computed in ``_step``, which sees the action and the step's
    result; at a reset it is ``False``."""

    def __init__(self) -> None:
        super().__init__(in_keys=["action"], out_keys=["no_torque"])

    def _step(self, tensordict, next_tensordict):
        action = tensordict.get("action")
        next_tensordict.set("no_torque", (action == ZERO_TORQUE).reshape(*next_tensordict.batch_size, 1))
        return next_tensordict

    def _reset(self, tensordict, tensordict_reset):
        tensordict_reset.set("no_torque", torch.zeros((*tensordict_reset.batch_size, 1), dtype=torch.bool))
        return tensordict_reset

    def transform_observation_spec(self, observation_spec):
        shape = (*observation_spec.shape, 1)
        observation_spec["no_torque"] = Categorical(2, shape, dtype=torch.bool, device=observation_spec.device)
        return observation_spec


def _make_one(seed: int, max_steps: int) -> GymEnv:
    env = GymEnv("Acrobot-v1", max_episode_steps=max_steps, categorical_action_encoding=True)
    env.set_seed(seed)
    return env


def _make_env(num_envs: int, seed: int, *, max_steps: int) -> TransformedEnv:
    factories = [functools.partial(_make_one, seed + i, max_steps) for i in range(num_envs)]
    return TransformedEnv(SerialEnv(num_envs, factories), TorqueUse())


def idle_share(episodes, valid) -> torch.Tensor:
    """The user's episode-level wish: the percentage of an episode's steps taken without torque. A share, not a sum:
    a sum of idle steps would rate the long, random episodes of early training highest (a third of a random
    episode's 500 steps is idle), teaching the intent model to swing up late."""
    idle = episodes.get(("next", "no_torque")).reshape(valid.shape) & valid
    return 100.0 * idle.float().sum(-1) / valid.float().sum(-1)


def acrobot(max_steps: int = 500) -> EnvRegistration:
    """Acrobot-v1 (−1 per step until the tip swings above the bar, at most ``max_steps`` steps), with the wish
    "swing up with little torque": the registration's ``idle`` (``+1`` per step taken with the zero-torque action), or,
    as ``configs/acrobot.yaml`` uses it, the share of such steps (:func:`idle_share`, an episode-level wish).

    Metrics: ``idle_percent`` (% of the steps without torque, ↑) and ``score`` (the return, ↑, negative).
    The target's ``score_floor`` is the return of an episode that never swings up: retention is then the share of
    the DQN's gain over never solving it.
    """
    return EnvRegistration(
        "acrobot",
        functools.partial(_make_env, max_steps=max_steps),
        signals=("no_torque",),
        wishes={"idle": {"no_torque": 1.0}},
        metrics=[
            Metric("idle_percent", mean_signal_metric("no_torque", 100.0), True, wishes=("idle",)),
            Metric("score", episode_return, True),
        ],
        targets={
            "idle": {"adherence": {"idle_percent": {"gap": 0.9}}, "score_ratio": 0.95, "score_floor": -float(max_steps)}
        },
    )
