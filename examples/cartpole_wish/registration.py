"""CartPole as a torchrl_fusion environment: the env factory, the per-step signals of the wish, metrics, target."""

from __future__ import annotations

import functools

import torch
from torchrl.data import Categorical, Unbounded
from torchrl.envs import GymEnv, SerialEnv, TransformedEnv
from torchrl.envs.transforms import Transform

from torchrl_fusion.envs import EnvRegistration, Metric, episode_return, mean_signal_metric


class CartSide(Transform):
    """Records, with every step, the signals the user's wish reads: ``cart_position`` (x, metres from the centre)
    and ``cart_right`` (``x > right_of``)."""

    def __init__(self, right_of: float = 0.0) -> None:
        super().__init__(in_keys=["observation"], out_keys=["cart_position", "cart_right"])
        self.right_of = float(right_of)

    def _signals(self, tensordict):
        position = tensordict.get("observation")[..., :1]
        tensordict.set("cart_position", position.clone())
        tensordict.set("cart_right", position > self.right_of)
        return tensordict

    def _call(self, next_tensordict):
        return self._signals(next_tensordict)

    def _reset(self, tensordict, tensordict_reset):
        return self._signals(tensordict_reset)

    def transform_observation_spec(self, observation_spec):
        shape = (*observation_spec.shape, 1)
        observation_spec["cart_position"] = Unbounded(shape, device=observation_spec.device)
        observation_spec["cart_right"] = Categorical(2, shape, dtype=torch.bool, device=observation_spec.device)
        return observation_spec


def _make_one(seed: int, max_steps: int) -> GymEnv:
    env = GymEnv("CartPole-v1", max_episode_steps=max_steps, categorical_action_encoding=True)
    env.set_seed(seed)
    return env


def _make_env(num_envs: int, seed: int, *, max_steps: int, right_of: float) -> TransformedEnv:
    factories = [functools.partial(_make_one, seed + i, max_steps) for i in range(num_envs)]
    return TransformedEnv(SerialEnv(num_envs, factories), CartSide(right_of))


def cartpole(max_steps: int = 200, right_of: float = 0.0) -> EnvRegistration:
    """CartPole-v1 (1 per step while the pole stands, at most ``max_steps`` steps), with the wish "keep the cart on
    the right" (``+1`` per step with ``x > right_of``).

    Metrics: ``right_percent`` (% of the steps with the cart on the right, ↑) and ``score`` (the return, ↑).
    """
    return EnvRegistration(
        "cartpole",
        functools.partial(_make_env, max_steps=max_steps, right_of=right_of),
        signals=("cart_right", "cart_position"),
        wishes={"right": {"cart_right": 1.0}},
        metrics=[
            Metric("right_percent", mean_signal_metric("cart_right", 100.0), True, wishes=("right",)),
            Metric("score", episode_return, True),
        ],
        targets={"right": {"adherence": {"right_percent": {"gap": 0.9}}, "score_ratio": 0.95}},
    )
