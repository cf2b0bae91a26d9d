"""The paper's environments as TorchRL envs, each recording the per-step signals the user's feedback needs."""

from torchrl_fusion.envs.cells import CellFeatures
from torchrl_fusion.envs.grid_navigation import GRID_ACTIONS, GridNavigationEnv
from torchrl_fusion.envs.highway import (
    HIGHWAY_ACTIONS,
    HIGHWAY_CONFIG,
    EgoSpeedFeatures,
    HighwayFeatures,
    make_highway_env,
)
from torchrl_fusion.envs.point_navigation import PointNavigationEnv
from torchrl_fusion.envs.pong import PONG_ACTIONS, PONG_STATE_KEYS, PongEnv
from torchrl_fusion.envs.regions import (
    GRID_DESIRED,
    GRID_UNDESIRED,
    HIGHWAY_LANES,
    PONG_BANDS,
    CellRectangle,
    HighwayLanes,
    PongBands,
)
from torchrl_fusion.envs.registration import (
    EnvRegistration,
    IntentFeatures,
    Metric,
    episode_return,
    mean_signal_metric,
    sum_signal_metric,
)

__all__ = [
    "CellFeatures",
    "EnvRegistration",
    "IntentFeatures",
    "Metric",
    "episode_return",
    "mean_signal_metric",
    "sum_signal_metric",
    "GRID_ACTIONS",
    "HIGHWAY_ACTIONS",
    "HIGHWAY_CONFIG",
    "EgoSpeedFeatures",
    "HighwayFeatures",
    "PONG_ACTIONS",
    "PONG_STATE_KEYS",
    "PointNavigationEnv",
    "PongEnv",
    "make_highway_env",
    "GRID_DESIRED",
    "GRID_UNDESIRED",
    "HIGHWAY_LANES",
    "PONG_BANDS",
    "CellRectangle",
    "GridNavigationEnv",
    "HighwayLanes",
    "PongBands",
]
