"""CliffWalking as a torchrl_fusion environment: the env factory, the one-hot cell, the wish's signal, metrics."""

from __future__ import annotations

import functools

import torch
from torchrl.data import Categorical, Unbounded
from torchrl.envs import GymEnv, SerialEnv, TransformedEnv
from torchrl.envs.transforms import Transform

from torchrl_fusion.envs import EnvRegistration, Metric, episode_return, mean_signal_metric

ROWS, COLUMNS = 4, 12  # CliffWalking-v1: start at the bottom-left, the goal at the bottom-right, the cliff between
EDGE = tuple(range(2 * COLUMNS + 1, 3 * COLUMNS - 1))  # the cells right above the cliff (row 2, columns 1–10)


class CellFeatures(Transform):
    """Replaces the cell index with its one-hot (``observation``, 48 floats: what the Q-network and the intent model
    read) and records the wish's signal ``on_edge``: the agent stands right above the cliff."""

    def __init__(self) -> None:
        super().__init__(in_keys=["observation"], out_keys=["observation", "on_edge"])
        self.register_buffer("edge", torch.tensor(EDGE))

    def _features(self, tensordict):
        cell = tensordict.get("observation")
        if cell.is_floating_point():  # already one-hot (a transform applied twice)
            return tensordict
        tensordict.set("on_edge", torch.isin(cell, self.edge).unsqueeze(-1))
        tensordict.set("observation", torch.nn.functional.one_hot(cell, ROWS * COLUMNS).float())
        return tensordict

    def _call(self, next_tensordict):
        return self._features(next_tensordict)

    def _reset(self, tensordict, tensordict_reset):
        return self._features(tensordict_reset)

    def transform_observation_spec(self, observation_spec):
        shape = observation_spec["observation"].shape
        device = observation_spec.device
        observation_spec["observation"] = Unbounded((*shape, ROWS * COLUMNS), device=device)
        observation_spec["on_edge"] = Categorical(2, (*shape, 1), dtype=torch.bool, device=device)
        return observation_spec


def _make_one(seed: int, max_steps: int) -> GymEnv:
    env = GymEnv("CliffWalking-v1", max_episode_steps=max_steps, categorical_action_encoding=True)
    env.set_seed(seed)
    return env


def _make_env(num_envs: int, seed: int, *, max_steps: int) -> TransformedEnv:
    factories = [functools.partial(_make_one, seed + i, max_steps) for i in range(num_envs)]
    return TransformedEnv(SerialEnv(num_envs, factories), CellFeatures())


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
