"""The three environments of the paper as :class:`~torchrl_fusion.envs.registration.EnvRegistration` factories.

Each is what a config's ``env.registration`` node names (``_target_: torchrl_fusion.envs.registrations.grid``,
with the options as further keys); a user's own environment is a function like these in the user's package.
"""

from __future__ import annotations

import functools

import torch
from torch import nn
from torchrl.envs import ObservationNorm, SerialEnv, TransformedEnv

from torchrl_fusion.envs.grid_navigation import GridNavigationEnv
from torchrl_fusion.envs.highway import HIGHWAY_CONFIG, EgoSpeedFeatures, make_highway_env
from torchrl_fusion.envs.pong import PONG_OBSERVATION_SCALE, PongEnv
from torchrl_fusion.envs.regions import HIGHWAY_LANES, CellRectangle
from torchrl_fusion.envs.registration import (
    EnvRegistration,
    IntentFeatures,
    Metric,
    episode_return,
    mean_signal_metric,
    sum_signal_metric,
)
from torchrl_fusion.envs.render import GridRenderer, HighwayRenderer, PongRenderer

__all__ = ["GridCNN", "GridCellOneHot", "grid", "highway", "pong"]

# This project's target for dynamic fusion (beyond the paper), per wish: the adherence metrics and, for each,
# the share of the DQN → best-adhering-baseline gap to close ("gap") or an absolute floor ("at_least"); and the
# task score to keep: a share of DQN's ("score_ratio") or an absolute floor ("score_at_least").
_GAP = {"gap": 0.9}


class GridCNN(nn.Module):
    """The paper's DQN CNN for 40×40 frames: channels 32/64/64, kernels 11/5/3, strides 2/2/1, FC 512."""

    def __init__(self, num_actions: int) -> None:
        super().__init__()
        self.net = nn.Sequential(
            nn.Conv2d(1, 32, 11, 2),
            nn.ReLU(),
            nn.Conv2d(32, 64, 5, 2),
            nn.ReLU(),
            nn.Conv2d(64, 64, 3, 1),
            nn.ReLU(),
            nn.Flatten(),
            nn.Linear(64 * 4 * 4, 512),
            nn.ReLU(),
            nn.Linear(512, num_actions),
        )

    def forward(self, pixels: torch.Tensor) -> torch.Tensor:
        batch = pixels.shape[:-3]
        return self.net(pixels.reshape(-1, *pixels.shape[-3:])).reshape(*batch, -1)


class GridCellOneHot(nn.Module):
    """The grid agent's cell ``(x, y)`` as a one-hot over the ``grid_size²`` cells.

    A tabular state featuriser: with it the RUDDER cell's input (one tanh layer) can single out any set
    of cells, e.g. a rectangular region, which it cannot do from the two raw coordinates.
    """

    def __init__(self, grid_size: int) -> None:
        super().__init__()
        self.grid_size = int(grid_size)

    def forward(self, position: torch.Tensor) -> torch.Tensor:
        # Continuous positions (PointNavigationEnv) fall in the cell below them; the far edge in the last cell.
        cell = position.long().clamp(0, self.grid_size - 1)
        cell = cell[..., 0] * self.grid_size + cell[..., 1]
        return nn.functional.one_hot(cell, self.grid_size**2).to(torch.get_default_dtype())


def _make_grid(num_envs: int, seed: int, *, pixels: bool, **options) -> GridNavigationEnv:
    return GridNavigationEnv(batch_size=[num_envs], pixels=pixels, coordinates=True, seed=seed, **options)


def _reached_target(episode) -> float:
    return float(episode.get(("next", "terminated")).any())


def _desired_reached(episode) -> float:
    return float(episode.get(("next", "in_desired")).any())


def grid(
    grid_size: int = 10, start=(0, 0), target=(0, 9), max_steps: int = 20, observation: str = "coordinates"
) -> EnvRegistration:
    """2D navigation (:class:`~torchrl_fusion.envs.GridNavigationEnv`).

    Args:
        grid_size, max_steps: as the env's.
        start: an ``(x, y)`` cell, ``{x_min, x_max, y_min, y_max}`` (a random cell of that rectangle at every reset)
            or ``None`` (a random cell).
        target: an ``(x, y)`` cell or ``None``.
        observation: ``"coordinates"`` (the 4 scaled coordinates, an MLP) or ``"pixels"`` (the paper's 40×40
            frames and CNN; the intent model then reads them through the VAE, ``intent.features=vae``).

    Metrics: ``desired_visits`` / ``undesired_visits`` (steps in the regions), ``score`` (1 when the target is
    reached) and ``desired_reached`` (1 when the desired region is entered at all: the checkpoint reading of
    preference, this project's own).
    """
    if observation not in ("coordinates", "pixels"):
        raise ValueError(f"grid observation must be 'coordinates' or 'pixels', got {observation!r}.")
    if isinstance(start, dict):
        start = CellRectangle(**start)
    elif start is not None:
        start = tuple(start)
    target = None if target is None else tuple(target)
    pixels = observation == "pixels"
    make_env = functools.partial(
        _make_grid, pixels=pixels, grid_size=grid_size, start=start, target=target, max_steps=max_steps
    )
    preference = {"desired_reached": {"at_least": 0.9}}
    return EnvRegistration(
        "grid",
        make_env,
        render=GridRenderer(grid_size),
        observation_key="pixels" if pixels else "observation",
        signals=("in_desired", "in_undesired"),
        metrics=[
            Metric("desired_visits", sum_signal_metric("in_desired"), True, wishes=("preference", "mixed")),
            Metric("undesired_visits", sum_signal_metric("in_undesired"), False, wishes=("avoidance", "mixed")),
            Metric("score", _reached_target, True),
            Metric("desired_reached", _desired_reached, True, main=False, wishes=("preference", "mixed"), own=True),
        ],
        q_network=GridCNN if pixels else None,
        intent_features={"cell_onehot": lambda: IntentFeatures("position", GridCellOneHot(grid_size), grid_size**2)},
        # In the grid the desired region is a checkpoint: visiting it (in ≥ 90 % of episodes) is the adherence, not
        # the number of steps spent there, which RUDDER and MORL maximise by never leaving.
        targets={
            "preference": {"adherence": preference, "score_at_least": 0.99},
            "mixed": {"adherence": {**preference, "undesired_visits": _GAP}, "score_at_least": 0.99},
            "avoidance": {"adherence": {"undesired_visits": _GAP}, "score_ratio": 0.95},
        },
    )


def _make_pong(num_envs: int, seed: int, **options) -> TransformedEnv:
    env = PongEnv(batch_size=[num_envs], seed=seed, **options)
    # Raw PLE values (pixels, px/s) rescaled to O(1): the task DQN learns with it, not without (REPRODUCTION.md).
    scale = 1.0 / torch.tensor(PONG_OBSERVATION_SCALE)
    return TransformedEnv(env, ObservationNorm(loc=torch.zeros_like(scale), scale=scale, in_keys=["observation"]))


def _final_reward(episode) -> float:
    return episode.get(("next", "reward"))[-1].float().item()


def pong(max_steps: int = 1000) -> EnvRegistration:
    """Pong (:class:`~torchrl_fusion.envs.PongEnv`, PLE's dynamics), observations rescaled to O(1).

    Metrics: ``desired_percent`` (% of steps with the paddle in the centre band) and ``score`` (the game's final
    reward: 1 for a win, 0.5 for surviving ``max_steps``).
    """
    return EnvRegistration(
        "pong",
        functools.partial(_make_pong, max_steps=max_steps),
        render=PongRenderer(),
        signals=("in_desired", "in_undesired"),
        metrics=[
            Metric("desired_percent", mean_signal_metric("in_desired", 100.0), True, wishes=("preference", "mixed")),
            Metric("score", _final_reward, True),
        ],
        targets={"preference": {"adherence": {"desired_percent": _GAP}, "score_ratio": 0.95}},
    )


def _make_highway(num_envs: int, seed: int, config: dict | None = None) -> SerialEnv:
    factories = [functools.partial(make_highway_env, seed=seed + i, config=config) for i in range(num_envs)]
    return SerialEnv(num_envs, factories)


def _speeding_percent(limit: float):
    def metric(episode) -> float:
        return 100.0 * (episode.get(("next", "speed")) > limit).float().sum().item() / episode.shape[0]

    return metric


def _ego_speed_features(observation_size: int) -> IntentFeatures:
    module = EgoSpeedFeatures(observation_size)
    return IntentFeatures("observation", module, module.num_features, extra_keys=("speed",))


def highway(config: dict | None = None, speed_limit: float = HIGHWAY_LANES.speed_limit) -> EnvRegistration:
    """Highway (``highway-fast-v0`` in the paper's configuration, :func:`~torchrl_fusion.envs.make_highway_env`).

    Args:
        config: overrides of :data:`~torchrl_fusion.envs.HIGHWAY_CONFIG`.
        speed_limit: the limit of the ``speed_violations_percent`` metric (the conflict experiment's).

    Metrics: steps in the preferred lane 2 / the avoided lane 0, collisions (``hits``), the return (``score``),
    and the % of steps in lane 2 and above the speed limit (the conflict and binary tables' columns).

    Intent featurisers: ``"observation"`` (the paper's) and ``"observation_speed"``, the observation with the ego's
    speed after it (:class:`~torchrl_fusion.envs.EgoSpeedFeatures`: the observation clips the ego's vx).
    """
    lanes = {"desired_lane_visits": _GAP}
    settings = {**HIGHWAY_CONFIG, **(config or {})}
    observation_size = len(settings["observation"]["features"]) * int(settings["observation"]["vehicles_count"]) + 1
    with_speed = functools.partial(_ego_speed_features, observation_size)
    return EnvRegistration(
        "highway",
        functools.partial(_make_highway, config=dict(config or {})),
        render=HighwayRenderer(lanes=int(settings["lanes_count"])),
        intent_features={"observation_speed": with_speed},
        signals=("in_desired", "in_undesired", "lane", "speed", "crashed"),
        metrics=[
            Metric("desired_lane_visits", sum_signal_metric("in_desired"), True, wishes=("preference", "mixed")),
            Metric("undesired_lane_visits", sum_signal_metric("in_undesired"), False, wishes=("avoidance", "mixed")),
            Metric("hits", sum_signal_metric("crashed"), False),
            Metric("score", episode_return, True),
            Metric(
                "desired_lane_percent",
                mean_signal_metric("in_desired", 100.0),
                True,
                main=False,
                wishes=("preference", "mixed"),
            ),
            Metric("speed_violations_percent", _speeding_percent(speed_limit), False, main=False),
        ],
        targets={
            "preference": {"adherence": lanes, "score_ratio": 0.95},
            "avoidance": {"adherence": {"undesired_lane_visits": _GAP}, "score_ratio": 0.95},
            "mixed": {"adherence": {**lanes, "undesired_lane_visits": _GAP}, "score_ratio": 0.95},
        },
    )
