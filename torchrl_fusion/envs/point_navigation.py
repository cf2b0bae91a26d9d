"""Continuous 2D navigation: a point mass with bounded velocity reaches the grid's target; the grid's regions."""

from __future__ import annotations

from typing import Sequence

import torch
from tensordict import TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from torchrl_fusion.envs._common import done_specs, reset_mask, reset_output, step_output
from torchrl_fusion.envs.regions import POINT_DESIRED, POINT_UNDESIRED, CellRectangle

__all__ = ["PointNavigationEnv"]


def _as_point(value, name: str, size: float) -> torch.Tensor:
    point = torch.as_tensor(value, dtype=torch.float32)
    if point.shape != (2,) or not bool(torch.isfinite(point).all()) or (point < 0).any() or (point > size).any():
        raise ValueError(f"{name} must be an (x, y) point inside the {size}×{size} arena, got {value!r}.")
    return point


class PointNavigationEnv(EnvBase):
    """Batched continuous 2D navigation: steer a point to the target within ``max_steps`` steps.

    The continuous counterpart of :class:`~torchrl_fusion.envs.GridNavigationEnv`, on the same layout: the arena is
    ``[0, size]²`` in cell units (``y`` grows downwards), the agent starts near the centre of cell ``(0, 0)`` and the
    target is the centre of cell ``(0, 9)``; the desired checkpoint is the grid's, beside the straight path, and the
    undesired region lies across it (:data:`~torchrl_fusion.envs.regions.POINT_DESIRED`,
    :data:`~torchrl_fusion.envs.regions.POINT_UNDESIRED`), a point being in a region when its cell ``floor(x, y)`` is.

    Action: a velocity in ``[-1, 1]²`` (a ``Bounded`` spec), scaled by ``max_speed`` cells per step; the point stays
    inside the arena. Reward: the distance to the target gained this step times ``progress_reward`` (a dense signal
    for the task policy), minus ``step_cost``, plus 1 on reaching the target (within ``target_radius``), which
    terminates the episode; truncation after ``max_steps``. Every step records ``"in_desired"`` / ``"in_undesired"``.

    Observations: ``"observation"``, ``(x, y, target x, target y) / size``; ``"position"``, the point ``(x, y)``.

    Args:
        batch_size (sequence of int, optional): ``[]`` or ``[N]``. Defaults to ``[]``.

    Keyword Args:
        size (float, optional): the arena's side, in cells. Defaults to 10.
        start (tuple, optional): the start point. Defaults to ``(0.5, 0.5)``.
        start_jitter (float, optional): the start is drawn uniformly within this distance per coordinate (clipped to
            the arena). Defaults to 0.25.
        target (tuple, optional): the target point. Defaults to ``(0.5, 9.5)``.
        target_radius (float, optional): reached within this distance. Defaults to 0.75.
        max_speed (float, optional): cells per step at full action. Defaults to 1.
        progress_reward (float, optional): reward per cell of distance gained. Defaults to 1.
        step_cost (float, optional): subtracted at every step. Defaults to 0.1: with the progress reward alone, waiting
            costs nothing but the discount, and a SAC policy hovered short of the target.
        desired, undesired (sequence of CellRectangle, optional): the user's regions.
        max_steps (int, optional): the step limit. Defaults to 20.
        seed (int, optional): seed of the start jitter.

    Examples:
        >>> from torchrl.envs.utils import check_env_specs
        >>> env = PointNavigationEnv(batch_size=[3])
        >>> check_env_specs(env)
        >>> env.action_spec.shape, env.reset()["observation"].shape
        (torch.Size([3, 2]), torch.Size([3, 4]))
    """

    def __init__(
        self,
        batch_size: Sequence[int] = (),
        *,
        size: float = 10.0,
        start: tuple[float, float] = (0.5, 0.5),
        start_jitter: float = 0.25,
        target: tuple[float, float] = (0.5, 9.5),
        target_radius: float = 0.75,
        max_speed: float = 1.0,
        progress_reward: float = 1.0,
        step_cost: float = 0.1,
        desired: Sequence[CellRectangle] = POINT_DESIRED,
        undesired: Sequence[CellRectangle] = POINT_UNDESIRED,
        max_steps: int = 20,
        seed: int | None = None,
        device=None,
    ) -> None:
        super().__init__(batch_size=torch.Size(batch_size), device=device)
        if len(self.batch_size) > 1:
            raise ValueError(f"PointNavigationEnv supports batch_size [] or [N], got {list(self.batch_size)}.")
        if not size > 0 or not max_speed > 0 or not target_radius > 0 or start_jitter < 0 or max_steps < 1:
            raise ValueError(
                f"need size > 0, max_speed > 0, target_radius > 0, start_jitter >= 0, max_steps >= 1; got {size}, "
                f"{max_speed}, {target_radius}, {start_jitter}, {max_steps}."
            )
        self.size, self.max_speed, self.max_steps = float(size), float(max_speed), int(max_steps)
        self.target_radius, self.start_jitter = float(target_radius), float(start_jitter)
        self.progress_reward, self.step_cost = float(progress_reward), float(step_cost)
        self._start = _as_point(start, "start", size).to(self.device)
        self._target = _as_point(target, "target", size).to(self.device)
        if float((self._start - self._target).norm()) <= self.target_radius:
            raise ValueError(f"the start {tuple(start)} lies within target_radius of the target {tuple(target)}.")
        self.desired, self.undesired = tuple(desired), tuple(undesired)
        cells = int(torch.tensor(size).ceil())
        for region in (*self.desired, *self.undesired):
            region.check_inside(cells, "region")
        self._generator = torch.Generator(device=self.device or "cpu")
        if seed is not None:
            self._generator.manual_seed(seed)
        bs = self.batch_size
        self._position = torch.zeros((*bs, 2), device=self.device)
        self._steps = torch.zeros(bs, dtype=torch.long, device=self.device)
        self.observation_spec = Composite(
            observation=Bounded(0.0, 1.0, (*bs, 4), device=self.device),
            position=Bounded(0.0, self.size, (*bs, 2), device=self.device),
            in_desired=Categorical(2, (*bs, 1), dtype=torch.bool, device=self.device),
            in_undesired=Categorical(2, (*bs, 1), dtype=torch.bool, device=self.device),
            shape=bs,
        )
        self.action_spec = Bounded(-1.0, 1.0, (*bs, 2), device=self.device)
        self.reward_spec = Unbounded((*bs, 1), device=self.device)
        self.full_done_spec = done_specs(bs, self.device)

    def _in_regions(self, regions) -> torch.Tensor:
        cell = self._position.floor().long()
        inside = torch.zeros(self.batch_size, dtype=torch.bool, device=self.device)
        for region in regions:
            inside |= region.contains(cell[..., 0], cell[..., 1])
        return inside.unsqueeze(-1)

    def _distance(self) -> torch.Tensor:
        return (self._position - self._target).norm(dim=-1, keepdim=True)

    def _observation(self) -> dict:
        target = self._target.expand_as(self._position)
        return {
            "observation": torch.cat([self._position, target], -1) / self.size,
            "position": self._position.clone(),
            "in_desired": self._in_regions(self.desired),
            "in_undesired": self._in_regions(self.undesired),
        }

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        reset = reset_mask(tensordict, self.batch_size, self.device)
        jitter = torch.rand(self._position.shape, generator=self._generator, device=self.device) * 2 - 1
        start = (self._start + self.start_jitter * jitter).clamp(0.0, self.size)
        self._position = torch.where(reset.unsqueeze(-1), start, self._position)
        self._steps = torch.where(reset, 0, self._steps)
        return reset_output(self._observation(), self.batch_size, self.device)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get("action").reshape(*self.batch_size, 2).to(self._position.dtype)
        if not bool(torch.isfinite(action).all()):
            raise ValueError("PointNavigationEnv got a NaN or Inf action.")
        before = self._distance()
        velocity = action.clamp(-1.0, 1.0) * self.max_speed
        self._position = (self._position + velocity).clamp(0.0, self.size)
        self._steps = self._steps + 1
        after = self._distance()
        terminated = after <= self.target_radius
        truncated = (self._steps >= self.max_steps).unsqueeze(-1) & ~terminated
        reward = self.progress_reward * (before - after) + terminated.to(after.dtype) - self.step_cost
        return step_output(self._observation(), reward, terminated, truncated, self.batch_size, self.device)

    def _set_seed(self, seed: int | None) -> None:
        if seed is not None:
            self._generator.manual_seed(seed)
