"""A tiny batched corridor environment with an action mask, for tests, examples and docs."""

from __future__ import annotations

from typing import Sequence

import torch
from tensordict import TensorDictBase
from torchrl.data import Binary, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from torchrl_fusion.envs._common import done_specs, reset_mask, reset_output, step_output

__all__ = ["LineWorldEnv", "corridor_action_values"]

LEFT, STAY, RIGHT = 0, 1, 2


class LineWorldEnv(EnvBase):
    """A corridor of ``length`` cells; the goal is the last cell.

    Actions: 0 = left, 1 = stay, 2 = right. Moving off the corridor is illegal and masked in
    ``"action_mask"`` (an illegal action taken anyway leaves the agent in place). Reward +1 and
    termination on reaching the goal; truncation after ``max_steps`` steps. The observation is the
    one-hot position. Deterministic, fully batched in torch, with independent partial resets.

    Args:
        length (int, optional): number of cells. Defaults to 8.
        start (int or sequence of int, optional): start cell, one per sub-environment if a sequence.
            Defaults to 0.
        max_steps (int or sequence of int, optional): the step limit, one per sub-environment if a
            sequence. Defaults to 20.
        batch_size (sequence of int, optional): ``[]`` or ``[N]``. Defaults to ``[]``.

    Examples:
        >>> env = LineWorldEnv(length=4, start=[0, 2], batch_size=[2])
        >>> env.reset()["action_mask"]
        tensor([[False,  True,  True],
                [ True,  True,  True]])
    """

    def __init__(
        self,
        length: int = 8,
        start: int | Sequence[int] = 0,
        max_steps: int | Sequence[int] = 20,
        batch_size: Sequence[int] = (),
        device=None,
    ) -> None:
        super().__init__(batch_size=torch.Size(batch_size), device=device)
        if len(self.batch_size) > 1:
            raise ValueError(f"LineWorldEnv supports batch_size [] or [N], got {list(self.batch_size)}.")
        if length < 2:
            raise ValueError(f"length must be at least 2, got {length}.")
        self.length = int(length)
        self._start = torch.as_tensor(start, dtype=torch.long, device=self.device).expand(self.batch_size).clone()
        self._max_steps = (
            torch.as_tensor(max_steps, dtype=torch.long, device=self.device).expand(self.batch_size).clone()
        )
        if ((self._start < 0) | (self._start >= self.length - 1)).any():
            raise ValueError(
                f"start must lie in [0, {self.length - 2}] (the goal is cell {self.length - 1}), got {start}."
            )
        if (self._max_steps < 1).any():
            raise ValueError(f"max_steps must be >= 1, got {max_steps}.")
        self._position = self._start.clone()
        self._step_count = torch.zeros_like(self._start)

        bs = self.batch_size
        self.observation_spec = Composite(
            observation=Unbounded((*bs, self.length), device=self.device),
            position=Unbounded((*bs, 1), dtype=torch.long, device=self.device),
            action_mask=Binary(n=3, shape=(*bs, 3), dtype=torch.bool, device=self.device),
            shape=bs,
        )
        self.action_spec = Categorical(3, shape=bs, device=self.device)
        self.reward_spec = Unbounded((*bs, 1), device=self.device)
        self.full_done_spec = done_specs(bs, self.device)

    def _observation(self) -> dict:
        mask = torch.ones((*self.batch_size, 3), dtype=torch.bool, device=self.device)
        mask[..., LEFT] = self._position > 0
        mask[..., RIGHT] = self._position < self.length - 1
        return {
            "observation": torch.nn.functional.one_hot(self._position, self.length).to(torch.float32),
            "position": self._position.unsqueeze(-1).clone(),
            "action_mask": mask,
        }

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        reset = reset_mask(tensordict, self.batch_size, self.device)
        self._position = torch.where(reset, self._start, self._position)
        self._step_count = torch.where(reset, 0, self._step_count)
        return reset_output(self._observation(), self.batch_size, self.device)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get("action").reshape(self.batch_size).to(torch.long)
        move = action - 1  # left -1, stay 0, right +1
        self._position = (self._position + move).clamp(0, self.length - 1)
        self._step_count = self._step_count + 1
        terminated = (self._position == self.length - 1).unsqueeze(-1)
        truncated = (self._step_count >= self._max_steps).unsqueeze(-1) & ~terminated
        return step_output(
            self._observation(), terminated.to(torch.float32), terminated, truncated, self.batch_size, self.device
        )

    def _set_seed(self, seed: int | None) -> None:
        # Deterministic dynamics: nothing to seed.
        return None


def corridor_action_values(
    length: int = 8, checkpoint: int = 3, gamma: float = 0.9
) -> tuple[torch.Tensor, torch.Tensor]:
    """The task's exact action values on :class:`LineWorldEnv` and a hand-made intent for a checkpoint cell.

    Returns ``(task, intent)``, each ``[length, 3]`` (cell × left/stay/right): ``task[s, a] = γ^d`` with ``d`` the
    distance to the goal left after taking ``a`` (+1 at the goal, discounted), and ``intent[s, a] =
    exp(−|cell after a − checkpoint|)``, highest for the action that leads to (or keeps the agent in) the checkpoint —
    the Q' of a user who wants the agent to linger there. Feed them to :func:`tabular_q_module`.

    Examples:
        >>> task, intent = corridor_action_values(length=4, checkpoint=1)
        >>> task[:-1].argmax(-1).tolist(), intent.argmax(-1).tolist()  # the task goes right, the intent to cell 1
        ([2, 2, 2], [2, 1, 0, 0])
    """
    cells = torch.arange(length)
    next_cell = (cells.unsqueeze(-1) + torch.tensor([LEFT - 1, STAY - 1, RIGHT - 1])).clamp(0, length - 1)
    task = gamma ** (length - 1 - next_cell).float()
    intent = torch.exp(-(next_cell - checkpoint).abs().float())
    return task, intent
