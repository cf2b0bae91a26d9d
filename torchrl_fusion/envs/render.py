"""Frames drawn from stored steps: what a person sees when scoring an episode, or watching a replay.

Each renderer maps a ``[T]`` tensordict of steps, as the trajectory storage holds them, to ``[T, H, W, 3]`` uint8 RGB
frames, from the stored observation and signals only (no live environment). An :class:`EnvRegistration` names one
as its ``render``. A renderer may say what its colours mean in a ``legend`` attribute, ``((meaning, (r, g, b)), ...)``:
the labelling page shows it beside the replay.
"""

from __future__ import annotations

import io
import math

import torch
from tensordict import TensorDictBase

from torchrl_fusion.envs.pong import PONG_OBSERVATION_SCALE
from torchrl_fusion.envs.regions import GRID_DESIRED, GRID_UNDESIRED, HIGHWAY_LANES, PONG_BANDS

__all__ = ["GridRenderer", "HighwayRenderer", "PongRenderer", "png_frame", "replay_frames", "replay_gif"]

WHITE, GREY, DARK = (255, 255, 255), (200, 200, 200), (60, 60, 60)
GREEN, RED, GOLD, BLUE = (150, 220, 150), (240, 150, 150), (240, 200, 40), (40, 90, 220)


def _canvas(steps: int, height: int, width: int, colour=WHITE) -> torch.Tensor:
    return torch.tensor(colour, dtype=torch.uint8).expand(steps, height, width, 3).clone()


def _box(frames: torch.Tensor, t: int, top: float, left: float, height: float, width: float, colour) -> None:
    h, w = frames.shape[1:3]
    top, left, height, width = (float(v) for v in (top, left, height, width))
    y0, x0 = max(round(top), 0), max(round(left), 0)
    y1, x1 = min(round(top + height), h), min(round(left + width), w)
    if y1 > y0 and x1 > x0:
        frames[t, y0:y1, x0:x1] = torch.tensor(colour, dtype=torch.uint8)


class GridRenderer:
    """The 2D navigation grid: desired cells green, undesired red, the target gold, the agent blue.

    Args:
        grid_size (int): cells per side. Defaults to 10.
        cell (int): pixels per cell. Defaults to 24.

    Examples:
        >>> from torchrl_fusion.envs import GridNavigationEnv
        >>> GridRenderer()(GridNavigationEnv(seed=0).rollout(5)).shape
        torch.Size([5, 240, 240, 3])
    """

    legend = (("desired cells", GREEN), ("undesired cells", RED), ("the target", GOLD), ("the agent", BLUE))

    def __init__(self, grid_size: int = 10, cell: int = 24) -> None:
        self.grid_size, self.cell = int(grid_size), int(cell)

    def __call__(self, steps: TensorDictBase) -> torch.Tensor:
        n, c = self.grid_size, self.cell
        frames = _canvas(steps.shape[0], n * c, n * c)
        position = steps.get("position").reshape(-1, 2).long()
        target = (steps.get("observation")[..., 2:4] * (n - 1)).round().long().reshape(-1, 2)
        for t in range(steps.shape[0]):
            for regions, colour in ((GRID_DESIRED, GREEN), (GRID_UNDESIRED, RED)):
                for r in regions:
                    _box(
                        frames,
                        t,
                        r.y_min * c,
                        r.x_min * c,
                        (r.y_max - r.y_min + 1) * c,
                        (r.x_max - r.x_min + 1) * c,
                        colour,
                    )
            _box(frames, t, target[t, 1] * c + 2, target[t, 0] * c + 2, c - 4, c - 4, GOLD)
            _box(frames, t, position[t, 1] * c + 5, position[t, 0] * c + 5, c - 10, c - 10, BLUE)
            frames[t, ::c, :] = torch.tensor(GREY, dtype=torch.uint8)  # grid lines
            frames[t, :, ::c] = torch.tensor(GREY, dtype=torch.uint8)
        return frames


class PongRenderer:
    """Pong from its stored (normalised) observation: the agent's paddle on the left (blue), the CPU's on the right,
    the ball; the desired centre band shaded green, the undesired edges red.

    Args:
        scale (int): pixels per screen pixel of PLE's 64 × 48 screen. Defaults to 4.
    """

    WIDTH, HEIGHT, PADDLE_HALF, AGENT_X, CPU_X = 64.0, 48.0, 3.5, 4.5, 59.5
    legend = (
        ("the agent's paddle (left)", BLUE),
        ("the CPU's paddle (right) and the ball", DARK),
        ("the desired centre band", GREEN),
        ("the undesired edges", RED),
    )

    def __init__(self, scale: int = 4) -> None:
        self.scale = int(scale)

    def __call__(self, steps: TensorDictBase) -> torch.Tensor:
        s = self.scale
        raw = steps.get("observation").reshape(steps.shape[0], -1) * torch.tensor(PONG_OBSERVATION_SCALE)
        frames = _canvas(steps.shape[0], int(self.HEIGHT * s), int(self.WIDTH * s))
        bands = PONG_BANDS
        for t in range(steps.shape[0]):
            player_y, cpu_y, ball_x, ball_y = (float(raw[t, i]) for i in (0, 2, 3, 4))
            _box(frames, t, bands.desired_low * s, 0, (bands.desired_high - bands.desired_low) * s, 3 * s, GREEN)
            _box(frames, t, 0, 0, bands.edge_low * s, 3 * s, RED)
            _box(frames, t, bands.edge_high * s, 0, (self.HEIGHT - bands.edge_high) * s, 3 * s, RED)
            _box(
                frames,
                t,
                (player_y - self.PADDLE_HALF) * s,
                (self.AGENT_X - 1) * s,
                2 * self.PADDLE_HALF * s,
                2 * s,
                BLUE,
            )
            _box(frames, t, (cpu_y - self.PADDLE_HALF) * s, (self.CPU_X - 1) * s, 2 * self.PADDLE_HALF * s, 2 * s, DARK)
            _box(frames, t, (ball_y - 1) * s, (ball_x - 1) * s, 2 * s, 2 * s, DARK)
        return frames


class HighwayRenderer:
    """Highway top-down from the stored kinematics (the 5 nearest vehicles, relative to the ego car, normalised by
    highway-env's feature ranges) and the ego lane: lanes left to right top to bottom, the desired lane green, the
    avoided one red, the ego car blue, the others grey; the view spans 50 m behind to 100 m ahead.

    Args:
        lanes (int): lane count. Defaults to 4.
        lane_width (float): metres. Defaults to 4 (highway-env's).
    """

    AHEAD, BEHIND, PX_PER_M, LANE_PX, CAR_M, X_RANGE, Y_RANGE = 100.0, 50.0, 3.0, 24, 5.0, 100.0, 100.0
    legend = (("the ego car", BLUE), ("other cars", DARK), ("the desired lane", GREEN), ("the avoided lane", RED))

    def __init__(self, lanes: int = 4, lane_width: float = 4.0) -> None:
        self.lanes, self.lane_width = int(lanes), float(lane_width)

    def __call__(self, steps: TensorDictBase) -> torch.Tensor:
        width, lane_px = int((self.AHEAD + self.BEHIND) * self.PX_PER_M), self.LANE_PX
        frames = _canvas(steps.shape[0], self.lanes * lane_px, width, GREY)
        observation = steps.get("observation").reshape(steps.shape[0], -1)
        vehicles = observation[:, :25].reshape(-1, 5, 5)  # presence, x, y, vx, vy
        lane = steps.get("lane").reshape(-1).long() if "lane" in steps.keys() else observation[:, 25].round().long()
        ego_x = self.BEHIND * self.PX_PER_M
        for t in range(steps.shape[0]):
            for index, colour in ((HIGHWAY_LANES.desired, GREEN), (HIGHWAY_LANES.undesired, RED)):
                _box(frames, t, index * lane_px, 0, lane_px, width, colour)
            for boundary in range(1, self.lanes):
                frames[t, boundary * lane_px, ::8] = torch.tensor(WHITE, dtype=torch.uint8)
            ego_row = (int(lane[t]) + 0.5) * lane_px
            for v in range(5):
                presence, x, y = (float(vehicles[t, v, i]) for i in range(3))
                if v > 0 and presence < 0.5:
                    continue
                left = ego_x - self.CAR_M * self.PX_PER_M / 2 + (0.0 if v == 0 else x * self.X_RANGE * self.PX_PER_M)
                row = ego_row + (0.0 if v == 0 else y * self.Y_RANGE / self.lane_width * lane_px)
                _box(
                    frames,
                    t,
                    row - lane_px * 0.3,
                    left,
                    lane_px * 0.6,
                    self.CAR_M * self.PX_PER_M,
                    BLUE if v == 0 else DARK,
                )
        return frames


def replay_frames(steps: TensorDictBase, render, max_frames: int = 300) -> tuple[torch.Tensor, torch.Tensor]:
    """One episode's ``[T]`` steps drawn by ``render``: ``(frames [F, H, W, 3] uint8, step [F])``, every k-th step
    when the episode has more than ``max_frames`` steps, the last step always shown; ``step`` is each frame's step.

    Examples:
        >>> from torchrl_fusion.envs import GridNavigationEnv
        >>> frames, step = replay_frames(GridNavigationEnv(seed=0).rollout(8), GridRenderer(), max_frames=3)
        >>> frames.shape, step.tolist()
        (torch.Size([4, 240, 240, 3]), [0, 3, 6, 7])
    """
    if isinstance(max_frames, bool) or int(max_frames) != max_frames or max_frames < 1:
        raise ValueError(f"max_frames must be a whole number >= 1, got {max_frames!r}.")
    stride = max(1, math.ceil(steps.shape[0] / max_frames))
    index = torch.arange(0, steps.shape[0], stride)
    if index[-1] != steps.shape[0] - 1:
        index = torch.cat([index, torch.tensor([steps.shape[0] - 1])])
    frames = render(steps[index])
    if frames.dtype != torch.uint8 or frames.ndim != 4 or frames.shape[0] != index.numel() or frames.shape[-1] != 3:
        raise ValueError(
            f"the render function must return [{index.numel()}, H, W, 3] uint8 frames for {index.numel()} steps, got "
            f"{tuple(frames.shape)} {frames.dtype}."
        )
    return frames, index


def png_frame(frame: torch.Tensor) -> bytes:
    """One ``[H, W, 3]`` uint8 frame as PNG bytes (imageio)."""
    import imageio.v3 as iio

    buffer = io.BytesIO()
    iio.imwrite(buffer, frame.numpy(), extension=".png")
    return buffer.getvalue()


def replay_gif(steps: TensorDictBase, render, max_frames: int = 300, fps: int = 8) -> bytes:
    """One episode's ``[T]`` steps as an animated GIF (imageio) of :func:`replay_frames`."""
    import imageio.v3 as iio

    frames, _ = replay_frames(steps, render, max_frames)
    buffer = io.BytesIO()
    iio.imwrite(buffer, frames.numpy(), extension=".gif", duration=int(1000 / fps), loop=0)
    return buffer.getvalue()
