"""Pong with PLE's dynamics in the authors' configuration (PLE is not on PyPI), batched in torch."""

from __future__ import annotations

from typing import Sequence

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Binary, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from torchrl_fusion.envs._common import done_specs, reset_mask, reset_output, step_output
from torchrl_fusion.envs.regions import PONG_BANDS, PongBands

__all__ = ["PongEnv", "PONG_ACTIONS", "PONG_STATE_KEYS", "PONG_OBSERVATION_SCALE", "paddle_return_bonus"]

PONG_ACTIONS = ("up", "down", "noop")
PONG_STATE_KEYS = ("player_y", "player_v", "cpu_y", "ball_x", "ball_y", "ball_vx", "ball_vy")
# The typical magnitude of each observation entry (screen height/width in px, the paddle's terminal speed of
# 7.2 px/frame, the ball's serve speed of 36 px/s): the recipes divide by it (an ObservationNorm), as raw values
# of up to ~50 are poor MLP inputs.
PONG_OBSERVATION_SCALE = (48.0, 7.2, 48.0, 64.0, 48.0, 36.0, 36.0)


class PongEnv(EnvBase):
    """Single-point Pong against PLE's CPU paddle; the agent plays the left paddle.

    Screen ``64×48`` (y grows downwards), ball radius 1, paddles ``1×7`` with their faces at
    x = 4.5 (agent) and x = 59.5 (CPU), ``dt = 1/fps`` with ``fps = 30``. Speeds are fractions of
    the screen height: player and CPU 0.5·H = 24 px/s, ball 0.75·H = 36 px/s.

    - Agent paddle: ``v += dy·dt`` (``dy = −24`` up, ``+24`` down, 0 no-op), ``v *= 0.9``, ``y += v``
      (``v`` in px/frame); ``y`` is clamped to ``[3.5, 44.5]`` with ``v = 0`` at the clamp.
    - CPU paddle: while the ball comes towards it (``vx >= 0``) in its half (``x >= W/2``) it moves
      ``speed·dt`` towards the ball's y, otherwise ``speed/4·dt`` towards the centre; same clamp.
    - Ball: ``pos += vel·dt``. Crossing a paddle's face within the paddle's ``y ± 3.5`` flips ``vx``,
      with magnitude ``|vx| − 0.05·speed`` off the agent's paddle (which also adds ``2·player_v`` to
      ``vy``) and ``|vx| + 0.05·speed`` off the CPU's, plus ``U[−0.0005, 0.0005)`` to ``vy``. The top and
      bottom walls reflect ``vy`` (``vy *= −0.99``) and nudge the ball 1 px inwards.
    - Serve: ball at the centre, ``vx = ±36`` (random side), ``vy ~ U[−18, 18)``; paddles centred.
    - The first point ends the game (MAX_SCORE 1): reward +1 for a win, 0 for a loss, and 0.5 on the
      last step when the game is truncated at ``max_steps`` (1000) steps.

    Observation ``[player_y, player_v, cpu_y, ball_x, ball_y, ball_vx, ball_vy]``; actions up, down,
    no-op (all always legal: ``"action_mask"`` is all True). ``"in_desired"`` / ``"in_undesired"``
    record whether the agent's paddle lies in the centre band / at the edges
    (:data:`~torchrl_fusion.envs.regions.PONG_BANDS`). The physics state lives in :attr:`state`.

    Args:
        batch_size (sequence of int, optional): ``[]`` or ``[N]``. Defaults to ``[]``.

    Keyword Args:
        max_steps (int, optional): the truncation horizon. Defaults to 1000.
        bands (PongBands, optional): the user's regions.
        seed (int, optional): seed of serves and bounce noise.

    Examples:
        >>> env = PongEnv(batch_size=[2], seed=0)
        >>> env.reset()["observation"].shape
        torch.Size([2, 7])
    """

    width, height = 64.0, 48.0
    fps = 30.0
    paddle_half_height = 3.5
    ball_radius = 1.0
    agent_face_x, cpu_face_x = 4.5, 59.5

    def __init__(
        self,
        batch_size: Sequence[int] = (),
        *,
        max_steps: int = 1000,
        bands: PongBands = PONG_BANDS,
        seed: int | None = None,
        device=None,
    ) -> None:
        super().__init__(batch_size=torch.Size(batch_size), device=device)
        if len(self.batch_size) > 1:
            raise ValueError(f"PongEnv supports batch_size [] or [N], got {list(self.batch_size)}.")
        if max_steps < 1:
            raise ValueError(f"max_steps must be >= 1, got {max_steps}.")
        self.max_steps = int(max_steps)
        self.bands = bands
        self.dt = 1.0 / self.fps
        self.paddle_speed = 0.5 * self.height
        self.ball_speed = 0.75 * self.height
        self._generator = torch.Generator(device=self.device or "cpu")
        if seed is not None:
            self._generator.manual_seed(seed)
        bs = self.batch_size
        zeros = lambda: torch.zeros(bs, device=self.device)  # noqa: E731
        self.state = TensorDict({key: zeros() for key in PONG_STATE_KEYS}, batch_size=bs, device=self.device)
        self.state["step_count"] = torch.zeros(bs, dtype=torch.long, device=self.device)
        self.observation_spec = Composite(
            observation=Unbounded((*bs, 7), device=self.device),
            action_mask=Binary(n=3, shape=(*bs, 3), dtype=torch.bool, device=self.device),
            in_desired=Categorical(2, (*bs, 1), dtype=torch.bool, device=self.device),
            in_undesired=Categorical(2, (*bs, 1), dtype=torch.bool, device=self.device),
            shape=bs,
        )
        self.action_spec = Categorical(3, shape=bs, device=self.device)
        self.reward_spec = Unbounded((*bs, 1), device=self.device)
        self.full_done_spec = done_specs(bs, self.device)

    @property
    def paddle_range(self) -> tuple[float, float]:
        return self.paddle_half_height, self.height - self.paddle_half_height

    def _uniform(self, low: float, high: float) -> torch.Tensor:
        return low + (high - low) * torch.rand(self.batch_size, generator=self._generator, device=self.device)

    def _observation(self) -> dict:
        s = self.state
        player_y = s["player_y"].unsqueeze(-1)
        return {
            "observation": torch.stack([s[k] for k in PONG_STATE_KEYS], -1),
            "action_mask": torch.ones((*self.batch_size, 3), dtype=torch.bool, device=self.device),
            "in_desired": self.bands.in_desired(player_y),
            "in_undesired": self.bands.in_undesired(player_y),
        }

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        reset = reset_mask(tensordict, self.batch_size, self.device)
        side = torch.where(torch.rand(self.batch_size, generator=self._generator, device=self.device) < 0.5, -1.0, 1.0)
        serve = {
            "player_y": torch.full(self.batch_size, self.height / 2, device=self.device),
            "player_v": torch.zeros(self.batch_size, device=self.device),
            "cpu_y": torch.full(self.batch_size, self.height / 2, device=self.device),
            "ball_x": torch.full(self.batch_size, self.width / 2, device=self.device),
            "ball_y": torch.full(self.batch_size, self.height / 2, device=self.device),
            "ball_vx": side * self.ball_speed,
            "ball_vy": self._uniform(-0.5 * self.ball_speed, 0.5 * self.ball_speed),
        }
        for key, value in serve.items():
            self.state[key] = torch.where(reset, value, self.state[key])
        self.state["step_count"] = torch.where(reset, 0, self.state["step_count"])
        return reset_output(self._observation(), self.batch_size, self.device)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        s, dt, low, high = self.state, self.dt, *self.paddle_range
        action = tensordict.get("action").reshape(self.batch_size).long()
        # Agent paddle: accelerate, decay, move (v in px/frame), clamp with v = 0 at the clamp.
        dy = torch.where(action == 0, -self.paddle_speed, torch.where(action == 1, self.paddle_speed, 0.0))
        v = (s["player_v"] + dy * dt) * 0.9
        y = s["player_y"] + v
        clamped = (y < low) | (y > high)
        s["player_y"], s["player_v"] = y.clamp(low, high), torch.where(clamped, 0.0, v)
        # CPU paddle: chase the ball in its half while the ball comes towards it, else drift to the centre.
        chasing = (s["ball_vx"] >= 0) & (s["ball_x"] >= self.width / 2)
        target = torch.where(chasing, s["ball_y"], torch.full_like(s["ball_y"], self.height / 2))
        speed = torch.where(chasing, self.paddle_speed, self.paddle_speed / 4) * dt
        s["cpu_y"] = (s["cpu_y"] + torch.sign(target - s["cpu_y"]) * speed).clamp(low, high)
        # Ball.
        x0 = s["ball_x"]
        x1, y1 = x0 + s["ball_vx"] * dt, s["ball_y"] + s["ball_vy"] * dt
        vx, vy = s["ball_vx"], s["ball_vy"]
        r = self.ball_radius
        noise = self._uniform(-0.0005, 0.0005)
        hit_agent = (
            (vx < 0)
            & (x0 - r >= self.agent_face_x)
            & (x1 - r < self.agent_face_x)
            & ((y1 - s["player_y"]).abs() <= self.paddle_half_height)
        )
        hit_cpu = (
            (vx > 0)
            & (x0 + r <= self.cpu_face_x)
            & (x1 + r > self.cpu_face_x)
            & ((y1 - s["cpu_y"]).abs() <= self.paddle_half_height)
        )
        vx = torch.where(hit_agent, vx.abs() - 0.05 * self.ball_speed, vx)
        vx = torch.where(hit_cpu, -(vx.abs() + 0.05 * self.ball_speed), vx)
        vy = torch.where(hit_agent, vy + 2 * s["player_v"] + noise, torch.where(hit_cpu, vy + noise, vy))
        x1 = torch.where(hit_agent, self.agent_face_x + r, torch.where(hit_cpu, self.cpu_face_x - r, x1))
        top, bottom = y1 - r < 0, y1 + r > self.height
        vy = torch.where(top | bottom, -0.99 * vy, vy)
        y1 = torch.where(top, y1 + 1, torch.where(bottom, y1 - 1, y1))
        s["ball_x"], s["ball_y"], s["ball_vx"], s["ball_vy"] = x1, y1, vx, vy
        s["step_count"] = s["step_count"] + 1
        # The first point ends the game.
        won, lost = (x1 > self.width).unsqueeze(-1), (x1 < 0).unsqueeze(-1)
        terminated = won | lost
        truncated = (s["step_count"] >= self.max_steps).unsqueeze(-1) & ~terminated
        reward = torch.where(won, 1.0, torch.where(truncated, 0.5, 0.0))
        return step_output(self._observation(), reward, terminated, truncated, self.batch_size, self.device)

    def _set_seed(self, seed: int | None) -> None:
        if seed is not None:
            self._generator.manual_seed(seed)


def paddle_return_bonus(transition: TensorDictBase) -> torch.Tensor:
    """1 on the steps where the agent's paddle returns the ball (its ``vx`` turns from towards the agent to away).

    A training-reward term for the task DQN (``task.shaping``, see :class:`~torchrl_fusion.transforms.RewardShaping`):
    Pong's own reward is sparse — only a win (+1) or surviving 1,000 steps (0.5) pays, and a uniformly random
    policy wins about 1 % of its games — so the DQN is also paid a little for every return. Reads only the
    observation (the sign of ``ball_vx``, which a positive rescaling keeps).
    """
    vx = PONG_STATE_KEYS.index("ball_vx")
    before, after = transition.get("observation")[..., vx], transition.get(("next", "observation"))[..., vx]
    return ((before < 0) & (after > 0)).to(torch.get_default_dtype())
