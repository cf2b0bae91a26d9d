"""Taxi as a torchrl_fusion environment: the env factory, the one-hot state, the wish's signal, metrics."""

from __future__ import annotations

import functools

from torchrl.envs import GymEnv, SerialEnv, TransformedEnv

from torchrl_fusion.envs import CellFeatures, EnvRegistration, Metric, episode_return, mean_signal_metric

STATES = 500  # Taxi-v4: ((taxi row · 5 + taxi column) · 5 + passenger location) · 4 + destination
MIDDLE_ROW = tuple(range(200, 300))  # every state with the taxi in row 2, the one row without walls across the map


def _make_one(seed: int, max_steps: int) -> GymEnv:
    env = GymEnv("Taxi-v4", max_episode_steps=max_steps, categorical_action_encoding=True)
    env.set_seed(seed)
    return env


def _make_env(num_envs: int, seed: int, *, max_steps: int) -> TransformedEnv:
    factories = [functools.partial(_make_one, seed + i, max_steps) for i in range(num_envs)]
    # The one-hot state is what the networks read; in_middle_row, the taxi in row 2, what the wish reads.
    return TransformedEnv(SerialEnv(num_envs, factories), CellFeatures(STATES, {"in_middle_row": MIDDLE_ROW}))


def taxi(max_steps: int = 100) -> EnvRegistration:
    """Taxi-v4 (−1 a step, +20 for delivering the passenger, −10 for a pickup or drop-off where none is allowed; a
    random start; at most ``max_steps`` steps), with the wish "keep out of the middle row" (``−1`` per step in row
    2). Row 2 is the only row without a wall across the map, so the DQN's shortest routes between the left and the
    right side use it; routes through rows 3 and 1 avoid most of it at a few steps' cost.

    Metrics: ``middle_percent`` (% of the steps in row 2, ↓) and ``score`` (the return, ↑). The target's
    ``score_floor`` is the return of an episode that never delivers within ``max_steps`` steps.
    """
    return EnvRegistration(
        "taxi",
        functools.partial(_make_env, max_steps=max_steps),
        signals=("in_middle_row",),
        wishes={"off_middle_row": {"in_middle_row": -1.0}},
        metrics=[
            Metric("middle_percent", mean_signal_metric("in_middle_row", 100.0), False, wishes=("off_middle_row",)),
            Metric("score", episode_return, True),
        ],
        targets={
            "off_middle_row": {
                "adherence": {"middle_percent": {"gap": 0.9}},
                "score_ratio": 0.95,
                "score_floor": -float(max_steps),
            }
        },
    )
