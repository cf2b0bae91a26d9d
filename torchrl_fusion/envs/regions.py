"""The user's regions of every environment, in one place.

Each environment computes its per-step ``in_desired`` / ``in_undesired`` signals from these
definitions and stores them with every step; the simulated human (``torchrl_fusion.feedback``) and
the evaluation metrics read those stored signals, so feedback and metrics can never disagree.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

__all__ = [
    "CellRectangle",
    "GRID_DESIRED",
    "GRID_UNDESIRED",
    "POINT_DESIRED",
    "POINT_UNDESIRED",
    "PongBands",
    "PONG_BANDS",
    "HighwayLanes",
    "HIGHWAY_LANES",
]


@dataclass(frozen=True)
class CellRectangle:
    """Grid cells with ``x_min <= x <= x_max`` and ``y_min <= y <= y_max`` (inclusive, cell units)."""

    x_min: int
    x_max: int
    y_min: int
    y_max: int

    def __post_init__(self):
        if self.x_min > self.x_max or self.y_min > self.y_max:
            raise ValueError(f"empty region {self}: need x_min <= x_max and y_min <= y_max.")

    def contains(self, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        return (x >= self.x_min) & (x <= self.x_max) & (y >= self.y_min) & (y <= self.y_max)

    def check_inside(self, grid_size: int, name: str) -> None:
        if self.x_min < 0 or self.y_min < 0 or self.x_max >= grid_size or self.y_max >= grid_size:
            raise ValueError(f"{name} region {self} lies outside the {grid_size}×{grid_size} grid.")


# Default 2D-navigation layout (10×10 cells, start (0, 0), target (0, 9)): the shortest path runs along
# x = 0; the desired checkpoint is one column off it (a 2-step detour, so task and preference fit in 20
# steps) and the undesired region sits beside the path further on.
GRID_DESIRED = (CellRectangle(1, 2, 3, 4),)
GRID_UNDESIRED = (CellRectangle(1, 2, 6, 7),)

# Continuous 2D navigation (PointNavigationEnv, same start and target): the desired checkpoint is the grid's; the
# undesired region lies *across* the straight path (x in [0, 2), y in [6, 7)), not beside it: the grid's DQN has many
# shortest paths, some through the grid's region, while a point mass has one, which passes beside it.
POINT_DESIRED = GRID_DESIRED
POINT_UNDESIRED = (CellRectangle(0, 1, 6, 6),)


@dataclass(frozen=True)
class PongBands:
    """Player-paddle bands of Pong (screen y grows downwards; the paddle centre lies in [3.5, 44.5]).

    ``desired``: the centre band ``desired_low < y <= desired_high`` (the authors' feedback band 16 < y <= 31).
    ``undesired``: the edges, ``y <= edge_low`` or ``y >= edge_high``.
    """

    desired_low: float = 16.0
    desired_high: float = 31.0
    edge_low: float = 8.0
    edge_high: float = 40.0

    def in_desired(self, player_y: torch.Tensor) -> torch.Tensor:
        return (player_y > self.desired_low) & (player_y <= self.desired_high)

    def in_undesired(self, player_y: torch.Tensor) -> torch.Tensor:
        return (player_y <= self.edge_low) | (player_y >= self.edge_high)


PONG_BANDS = PongBands()


@dataclass(frozen=True)
class HighwayLanes:
    """Highway's preferred and avoided lanes (lane index 0 is the leftmost of 4) and the conflict speed limit."""

    desired: int = 2
    undesired: int = 0
    speed_limit: float = 25.0

    def in_desired(self, lane: torch.Tensor) -> torch.Tensor:
        return lane == self.desired

    def in_undesired(self, lane: torch.Tensor) -> torch.Tensor:
        return lane == self.undesired

    def speeding(self, speed: torch.Tensor) -> torch.Tensor:
        return speed > self.speed_limit


HIGHWAY_LANES = HighwayLanes()
