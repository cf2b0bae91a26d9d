"""Highway (``highway-fast-v0``) in the paper's configuration, as a torchrl ``GymWrapper``."""

from __future__ import annotations

import copy

import gymnasium as gym
import numpy as np
import torch
from torch import nn
from torchrl.data import Binary, Categorical, Composite, Unbounded
from torchrl.envs import GymWrapper
from torchrl.envs.gym_like import default_info_dict_reader

from torchrl_fusion.envs.regions import HIGHWAY_LANES, HighwayLanes

__all__ = ["HIGHWAY_CONFIG", "HIGHWAY_ACTIONS", "EgoSpeedFeatures", "HighwayFeatures", "make_highway_env"]

HIGHWAY_ACTIONS = ("LANE_LEFT", "IDLE", "LANE_RIGHT", "FASTER", "SLOWER")

HIGHWAY_CONFIG = {
    "lanes_count": 4,
    "duration": 50,
    "right_lane_reward": 0.0,
    "observation": {
        "type": "Kinematics",
        "vehicles_count": 5,
        "features": ["presence", "x", "y", "vx", "vy"],
        "features_range": {"x": [-100, 100], "y": [-100, 100], "vx": [-20, 20], "vy": [-20, 20]},
        "absolute": False,
        "order": "sorted",
        "normalize": True,
    },
}
"""The paper's ``highway-fast-v0`` settings (the authors' code): 4 lanes, 50 steps, no right-lane reward,
the kinematics of the 5 nearest vehicles (presence, x, y, vx, vy), relative, sorted and normalised."""


class EgoSpeedFeatures(nn.Module):
    """Intent features of Highway that carry the ego's speed: the observation values, then the ego speed.

    The Kinematics observation normalises vx to ``features_range`` (the paper's [−20, 20] m/s) and clips it, and
    the ego row is absolute, so the observation reads vx = 1 at every speed the ego drives (20–30 m/s). This
    featuriser reads the observation with the stored ``"speed"`` entry concatenated after it
    (:attr:`~torchrl_fusion.modules.IntentKeys.extra_observations`) and maps the speed linearly from the ego's
    target-speed range (``MDPVehicle.DEFAULT_TARGET_SPEEDS``, 20–30 m/s) to [−1, 1], as highway maps its other
    features. No weights: nothing to train or save.

    Args:
        observation_size (int, optional): values per observation (:class:`HighwayFeatures`' 26 by default).

    Examples:
        >>> features = EgoSpeedFeatures()
        >>> features(torch.cat([torch.zeros(2, 26), torch.tensor([[20.0], [30.0]])], -1))[:, -1]
        tensor([-1.,  1.])
    """

    def __init__(self, observation_size: int = 26) -> None:
        super().__init__()
        self.num_features = int(observation_size) + 1
        from highway_env.vehicle.controller import MDPVehicle

        low, high = float(min(MDPVehicle.DEFAULT_TARGET_SPEEDS)), float(max(MDPVehicle.DEFAULT_TARGET_SPEEDS))
        self.register_buffer("low", torch.tensor(low), persistent=False)
        self.register_buffer("high", torch.tensor(high), persistent=False)

    def forward(self, state: torch.Tensor) -> torch.Tensor:
        if state.shape[-1] != self.num_features:
            raise ValueError(
                f"EgoSpeedFeatures expects {self.num_features - 1} observation values and the speed "
                f"({self.num_features} per step), got {state.shape[-1]}."
            )
        speed = 2.0 * (state[..., -1:] - self.low) / (self.high - self.low) - 1.0
        return torch.cat([state[..., :-1], speed], dim=-1)


class HighwayFeatures(gym.Wrapper):
    """Flattens highway's kinematics (5×5 → 25) and appends the ego lane index (26 values).

    Adds to ``info`` (as numpy values, which torchrl's info reader needs): ``lane``, ``speed``,
    ``crashed``, ``action_mask`` (no LANE_LEFT in lane 0, no LANE_RIGHT in the last lane) and the
    user's ``in_desired`` / ``in_undesired`` lane signals.
    """

    def __init__(self, env: gym.Env, lanes: HighwayLanes = HIGHWAY_LANES) -> None:
        super().__init__(env)
        self.lanes = lanes
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(26,), dtype=np.float32)

    def _lane(self) -> int:
        return int(self.env.unwrapped.vehicle.lane_index[2])

    def _augment(self, observation, info: dict) -> tuple[np.ndarray, dict]:
        lane = self._lane()
        lanes_count = int(self.env.unwrapped.config["lanes_count"])
        mask = np.ones(5, dtype=bool)
        mask[0] = lane > 0
        mask[2] = lane < lanes_count - 1
        vehicle = self.env.unwrapped.vehicle
        info = {
            "lane": np.int64(lane),
            "speed": np.float32(vehicle.speed),
            "crashed": np.bool_(vehicle.crashed),
            "action_mask": mask,
            "in_desired": np.bool_(lane == self.lanes.desired),
            "in_undesired": np.bool_(lane == self.lanes.undesired),
        }
        features = np.concatenate([np.asarray(observation, dtype=np.float32).reshape(-1), [np.float32(lane)]])
        return features.astype(np.float32), info

    def reset(self, **kwargs):
        observation, info = self.env.reset(**kwargs)
        return self._augment(observation, info)

    def step(self, action):
        observation, reward, terminated, truncated, info = self.env.step(int(action))
        observation, info = self._augment(observation, info)
        return observation, np.float32(reward), terminated, truncated, info


def make_highway_env(
    seed: int | None = None,
    *,
    config: dict | None = None,
    lanes: HighwayLanes = HIGHWAY_LANES,
    device=None,
) -> GymWrapper:
    """``highway-fast-v0`` configured as in the paper, wrapped for torchrl.

    The configuration is applied before the first reset (highway applies settings at reset only).
    The tensordict carries the 26-value ``"observation"``, a categorical ``"action"`` over
    :data:`HIGHWAY_ACTIONS`, and per step ``"lane"``, ``"speed"``, ``"crashed"``, ``"action_mask"``,
    ``"in_desired"`` and ``"in_undesired"``. A top-level function, so ``functools.partial(make_highway_env,
    seed=...)`` can feed ``SerialEnv`` / ``ParallelEnv``.

    Note that in batched envs a mask read from a spec can be one step stale after a partial reset;
    the fused actor reads the recorded ``"action_mask"`` entry instead.

    Args:
        seed (int, optional): seeds the traffic (through the first ``reset(seed=...)``).

    Keyword Args:
        config (dict, optional): overrides merged into :data:`HIGHWAY_CONFIG`.
        lanes (HighwayLanes, optional): the user's lanes and the conflict speed limit.
    """
    import highway_env  # noqa: F401  (registers the highway environments)

    settings = copy.deepcopy(HIGHWAY_CONFIG)
    for key, value in (config or {}).items():
        settings[key] = value
    base = gym.make("highway-fast-v0")
    base.unwrapped.configure(settings)
    env = GymWrapper(HighwayFeatures(base, lanes), categorical_action_encoding=True, device=device)
    specs = Composite(
        lane=Unbounded((), dtype=torch.int64),
        speed=Unbounded((), dtype=torch.float32),
        crashed=Categorical(2, (), dtype=torch.bool),
        action_mask=Binary(n=5, shape=(5,), dtype=torch.bool),
        in_desired=Categorical(2, (), dtype=torch.bool),
        in_undesired=Categorical(2, (), dtype=torch.bool),
    )
    env.set_info_dict_reader(default_info_dict_reader(list(specs.keys()), spec=specs))
    if seed is not None:
        env.set_seed(seed)
    return env
