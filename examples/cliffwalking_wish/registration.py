"""CliffWalking as a torchrl_fusion environment: the env factory, the one-hot cell, the wish's signal, metrics."""

from __future__ import annotations

import functools

from torchrl.envs import GymEnv, SerialEnv, TransformedEnv

from torchrl_fusion.envs import CellFeatures, EnvRegistration, Metric, episode_return, mean_signal_metric

ROWS, COLUMNS = 4, 12  # CliffWalking-v1: start at the bottom-left, the goal at the bottom-right, the cliff between
EDGE = tuple(range(2 * COLUMNS + 1, 3 * COLUMNS - 1))  # the cells right above the cliff (row 2, columns 1–10)


def _make_one(seed: int, max_steps: int) -> GymEnv:
    env = GymEnv("CliffWalking-v1", max_episode_steps=max_steps, categorical_action_encoding=True)
    env.set_seed(seed)
    return env


def _make_env(num_envs: int, seed: int, *, max_steps: int) -> TransformedEnv:
    factories = [functools.partial(_make_one, seed + i, max_steps) for i in range(num_envs)]
    # The one-hot cell is what the networks read; on_edge, the agent right above the cliff, what the wish reads.
    return TransformedEnv(SerialEnv(num_envs, factories), CellFeatures(ROWS * COLUMNS, {"on_edge": EDGE}))


def cliffwalking(max_steps: int = 100) -> EnvRegistration:
    """CliffWalking-v1 (−1 a step, −100 and back to the start for a step into the cliff, at most ``max_steps``
    steps), with the wish "keep away from the edge" (``−1`` per step right above the cliff). The DQN's shortest path
    (13 steps, return −13) runs along the edge; a path one row up costs two more steps.

    Metrics: ``edge_percent`` (% of the steps on the edge, ↓) and ``score`` (the return, ↑, negative). The target's
    ``score_floor`` is the return of an episode that never reaches the goal within ``max_steps`` steps: retention is
    the share of the DQN's gain over that.
    """
    return EnvRegistration(
        "cliffwalking",
        functools.partial(_make_env, max_steps=max_steps),
        signals=("on_edge",),
        wishes={"away_from_edge": {"on_edge": -1.0}},
        metrics=[
            Metric("edge_percent", mean_signal_metric("on_edge", 100.0), False, wishes=("away_from_edge",)),
            Metric("score", episode_return, True),
        ],
        targets={
            "away_from_edge": {
                "adherence": {"edge_percent": {"gap": 0.9}},
                "score_ratio": 0.95,
                "score_floor": -float(max_steps),
            }
        },
    )
