"""2D navigation (paper §5): reach the target on a grid, observed as a 40×40 grayscale image."""

from __future__ import annotations

from typing import Sequence

import torch
from tensordict import TensorDictBase
from torchrl.data import Binary, Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from torchrl_fusion.envs._common import done_specs, reset_mask, reset_output, step_output
from torchrl_fusion.envs.regions import GRID_DESIRED, GRID_UNDESIRED, CellRectangle

__all__ = ["GridNavigationEnv", "GRID_ACTIONS"]

GRID_ACTIONS = ("up", "down", "left", "right")
_MOVES = torch.tensor([[0, -1], [0, 1], [-1, 0], [1, 0]])  # (dx, dy) per action; y grows downwards


def _as_cell(value, name: str, grid_size: int) -> torch.Tensor | None:
    if value is None:
        return None
    cell = torch.as_tensor(value, dtype=torch.long)
    if cell.shape != (2,) or (cell < 0).any() or (cell >= grid_size).any():
        raise ValueError(f"{name} must be an (x, y) cell inside the {grid_size}×{grid_size} grid, got {value!r}.")
    return cell


class GridNavigationEnv(EnvBase):
    """Batched 2D navigation: move on a grid to the target within ``max_steps`` steps.

    Four moves (up, down, left, right); a move that would leave the frame is illegal and masked in
    ``"action_mask"`` (taken anyway, it leaves the agent in place). Reward +1 on reaching the target,
    which terminates the episode; truncation after ``max_steps`` steps. Every step records whether
    the agent's new cell lies in the user's desired / undesired regions (``"in_desired"``,
    ``"in_undesired"``) — signals for the simulated human and the metrics, not for the task.

    Observations: ``"pixels"``, a ``1×H×W`` float image (``H = W = grid_size · cell_size``; agent 1.0,
    target 0.5, background 0), and ``"observation"``, the low-dimensional ``(agent x, agent y,
    target x, target y) / (grid_size − 1)``; either can be switched off. ``"position"`` holds the
    agent's cell.

    Batched in torch over ``batch_size=[N]`` sub-environments (no Python loop over them), with
    independent partial resets.

    Args:
        batch_size (sequence of int, optional): ``[]`` or ``[N]``. Defaults to ``[]``.

    Keyword Args:
        grid_size (int, optional): cells per side. Defaults to 10.
        cell_size (int, optional): pixels per cell side. Defaults to 4 (a 40×40 image).
        start (tuple, CellRectangle or None, optional): the agent's start cell ``(x, y)``; a
            :class:`~torchrl_fusion.envs.regions.CellRectangle` draws a random cell of it (not the target)
            at every reset; ``None`` a random cell of the whole grid (not the target). Defaults to ``(0, 0)``.
        target (tuple or None, optional): the target cell; ``None`` draws one at every reset.
            Defaults to ``(0, 9)``.
        desired (sequence of CellRectangle, optional): the desired regions. Defaults to
            :data:`~torchrl_fusion.envs.regions.GRID_DESIRED`.
        undesired (sequence of CellRectangle, optional): the undesired regions. Defaults to
            :data:`~torchrl_fusion.envs.regions.GRID_UNDESIRED`.
        max_steps (int, optional): the step limit. Defaults to 20.
        pixels (bool, optional): emit ``"pixels"``. Defaults to ``True``.
        coordinates (bool, optional): emit ``"observation"``. Defaults to ``True``.
        seed (int, optional): seed of the random starts and targets.

    Examples:
        >>> env = GridNavigationEnv(batch_size=[3])
        >>> td = env.reset()
        >>> td["pixels"].shape, td["action_mask"][0]
        (torch.Size([3, 1, 40, 40]), tensor([False,  True, False,  True]))
    """

    def __init__(
        self,
        batch_size: Sequence[int] = (),
        *,
        grid_size: int = 10,
        cell_size: int = 4,
        start: tuple[int, int] | CellRectangle | None = (0, 0),
        target: tuple[int, int] | None = (0, 9),
        desired: Sequence[CellRectangle] = GRID_DESIRED,
        undesired: Sequence[CellRectangle] = GRID_UNDESIRED,
        max_steps: int = 20,
        pixels: bool = True,
        coordinates: bool = True,
        seed: int | None = None,
        device=None,
    ) -> None:
        super().__init__(batch_size=torch.Size(batch_size), device=device)
        if len(self.batch_size) > 1:
            raise ValueError(f"GridNavigationEnv supports batch_size [] or [N], got {list(self.batch_size)}.")
        if grid_size < 2 or cell_size < 1 or max_steps < 1:
            raise ValueError(
                f"need grid_size >= 2, cell_size >= 1, max_steps >= 1; got {grid_size}, {cell_size}, {max_steps}."
            )
        if not (pixels or coordinates):
            raise ValueError("at least one of pixels and coordinates must be True.")
        self.grid_size, self.cell_size, self.max_steps = int(grid_size), int(cell_size), int(max_steps)
        self.emit_pixels, self.emit_coordinates = pixels, coordinates
        self._start_region = start if isinstance(start, CellRectangle) else None
        self._start = None if self._start_region is not None else _as_cell(start, "start", grid_size)
        self._target = _as_cell(target, "target", grid_size)
        if self._start is not None and self._target is not None and torch.equal(self._start, self._target):
            raise ValueError(f"start and target must differ, both are {tuple(start)}.")
        if self._start_region is not None:
            self._start_region.check_inside(grid_size, "start")
            region = self._start_region
            if self._target is not None and (region.x_min, region.y_min) == (region.x_max, region.y_max) == tuple(
                self._target.tolist()
            ):
                raise ValueError(f"the start region {region} holds only the target cell.")
        self.desired, self.undesired = tuple(desired), tuple(undesired)
        for region in self.desired:
            region.check_inside(grid_size, "desired")
        for region in self.undesired:
            region.check_inside(grid_size, "undesired")
        self._generator = torch.Generator(device=self.device or "cpu")
        if seed is not None:
            self._generator.manual_seed(seed)
        self._moves = _MOVES.to(self.device)
        bs = self.batch_size
        self._agent = torch.zeros((*bs, 2), dtype=torch.long, device=self.device)
        self._goal = torch.zeros((*bs, 2), dtype=torch.long, device=self.device)
        self._steps = torch.zeros(bs, dtype=torch.long, device=self.device)
        side = self.grid_size * self.cell_size
        specs = dict(
            position=Bounded(0, grid_size - 1, (*bs, 2), dtype=torch.long, device=self.device),
            action_mask=Binary(n=4, shape=(*bs, 4), dtype=torch.bool, device=self.device),
            in_desired=Categorical(2, (*bs, 1), dtype=torch.bool, device=self.device),
            in_undesired=Categorical(2, (*bs, 1), dtype=torch.bool, device=self.device),
        )
        if pixels:
            specs["pixels"] = Bounded(0.0, 1.0, (*bs, 1, side, side), device=self.device)
        if coordinates:
            specs["observation"] = Bounded(0.0, 1.0, (*bs, 4), device=self.device)
        self.observation_spec = Composite(specs, shape=bs)
        self.action_spec = Categorical(4, shape=bs, device=self.device)
        self.reward_spec = Unbounded((*bs, 1), device=self.device)
        self.full_done_spec = done_specs(bs, self.device)
        # Cell index of every pixel row/column, for drawing without a loop.
        self._pixel_cells = torch.arange(side, device=self.device) // self.cell_size

    # -- helpers --------------------------------------------------------------------------------
    def _in_regions(self, regions) -> torch.Tensor:
        x, y = self._agent[..., 0], self._agent[..., 1]
        inside = torch.zeros(self.batch_size, dtype=torch.bool, device=self.device)
        for region in regions:
            inside |= region.contains(x, y)
        return inside.unsqueeze(-1)

    def legal_actions(self) -> torch.Tensor:
        landing = self._agent.unsqueeze(-2) + self._moves
        return ((landing >= 0) & (landing < self.grid_size)).all(-1)

    def _draw(self) -> torch.Tensor:
        rows = self._pixel_cells.view(1, -1, 1)
        cols = self._pixel_cells.view(1, 1, -1)
        flat_agent, flat_goal = self._agent.reshape(-1, 2), self._goal.reshape(-1, 2)
        agent = (cols == flat_agent[:, 0].view(-1, 1, 1)) & (rows == flat_agent[:, 1].view(-1, 1, 1))
        goal = (cols == flat_goal[:, 0].view(-1, 1, 1)) & (rows == flat_goal[:, 1].view(-1, 1, 1))
        image = torch.where(agent, 1.0, torch.where(goal, 0.5, 0.0))
        return image.reshape(*self.batch_size, 1, *image.shape[-2:])

    def _observation(self) -> dict:
        out = {
            "position": self._agent.clone(),
            "action_mask": self.legal_actions(),
            "in_desired": self._in_regions(self.desired),
            "in_undesired": self._in_regions(self.undesired),
        }
        if self.emit_pixels:
            out["pixels"] = self._draw()
        if self.emit_coordinates:
            out["observation"] = torch.cat([self._agent, self._goal], -1).to(torch.float32) / (self.grid_size - 1)
        return out

    def _random_cells(
        self, count: int, avoid: torch.Tensor | None, region: CellRectangle | None = None
    ) -> torch.Tensor:
        """``count`` uniform cells of ``region`` (default: the whole grid), none equal to its row of ``avoid``."""

        def draw(n: int) -> torch.Tensor:
            if region is None:
                return torch.randint(self.grid_size, (n, 2), generator=self._generator, device=self.device)
            x = torch.randint(region.x_min, region.x_max + 1, (n,), generator=self._generator, device=self.device)
            y = torch.randint(region.y_min, region.y_max + 1, (n,), generator=self._generator, device=self.device)
            return torch.stack([x, y], -1)

        cells = draw(count)
        if avoid is not None:  # redraw collisions until none is left (few iterations on average)
            clash = (cells == avoid).all(-1)
            while clash.any():
                cells[clash] = draw(int(clash.sum()))
                clash = (cells == avoid).all(-1)
        return cells

    # -- EnvBase API ----------------------------------------------------------------------------
    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        reset = reset_mask(tensordict, self.batch_size, self.device)
        rows = reset.reshape(-1)
        count = int(rows.sum())
        goal, agent = self._goal.reshape(-1, 2).clone(), self._agent.reshape(-1, 2).clone()
        goal[rows] = self._target.to(self.device) if self._target is not None else self._random_cells(count, None)
        if self._start is not None:
            agent[rows] = self._start.to(self.device)
        else:
            agent[rows] = self._random_cells(count, goal[rows], self._start_region)
        self._goal, self._agent = goal.reshape(self._goal.shape), agent.reshape(self._agent.shape)
        self._steps = torch.where(reset, 0, self._steps)
        return reset_output(self._observation(), self.batch_size, self.device)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get("action").reshape(self.batch_size).long()
        landing = self._agent + self._moves[action]
        legal = ((landing >= 0) & (landing < self.grid_size)).all(-1, keepdim=True)
        self._agent = torch.where(legal, landing, self._agent)
        self._steps = self._steps + 1
        terminated = (self._agent == self._goal).all(-1, keepdim=True)
        truncated = (self._steps >= self.max_steps).unsqueeze(-1) & ~terminated
        return step_output(
            self._observation(), terminated.to(torch.float32), terminated, truncated, self.batch_size, self.device
        )

    def _set_seed(self, seed: int | None) -> None:
        if seed is not None:
            self._generator.manual_seed(seed)
