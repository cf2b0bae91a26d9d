"""The state-carrying transform of dynamic policy fusion: ``g`` and ``T_ψ`` per sub-environment."""

from __future__ import annotations

from typing import Callable

import torch
from tensordict import TensorDictBase
from torchrl.data import Composite, Unbounded

from torchrl_fusion.modules.keys import FusionKeys, set_derived
from torchrl_fusion.modules.temperature import SigmoidTemperatureSchedule
from torchrl_fusion.transforms._taken_action import TakenActionTransform

__all__ = ["DynamicTemperature"]


class DynamicTemperature(TakenActionTransform):
    """Tracks the accumulated human-induced reward ``g`` and the intent temperature ``T_ψ`` (Algorithm 1).

    Three entries of shape ``[*batch, 1]`` are registered in the observation spec, so rollouts,
    collectors and replay buffers carry them like any observation:

    - ``keys.accumulated_intent_reward``: ``g(t) = Σ_{t' ≤ t} r'_{t'}(a_{t'})``;
    - ``keys.intent_temperature``: ``T_ψ = schedule(g)``, used by the fused actor at the next step;
    - ``keys.last_intent_value``: ``Q'_t(a_t)``, the baseline of the next step's redistributed reward.

    At every reset, for the sub-environments being reset only, ``g = 0``, ``T_ψ = schedule(0)`` and
    ``Q'_{−1} = 0``; the other sub-environments keep their values (the reset values are written
    for every row and torchrl's partial-reset merge keeps the rows that were not reset).

    After each step it reads the fused actor's candidate redistributed rewards ``r_t(a)``
    (``keys.redistributed_reward``), the action taken and the action mask, and sets

    ``r'(a_t) = r_t(a_t) − mean_{a legal} r_t(a)``, ``g ← g + r'(a_t)``, ``T_ψ ← schedule(g)``.

    The mean of Eq. 5' is taken over the *legal* actions only: an illegal action can never be taken,
    so its value (whatever the intent model outputs for it) should not move the baseline. Because
    ``r_t(a) = Q'_t(a) − Q'_{t−1}(a_{t−1})`` shares its second term across actions, the shift
    cancels it: ``r'(a_t) = Q'_t(a_t) − mean_{a legal} Q'_t(a)``.

    For continuous actions (:class:`~torchrl_fusion.modules.ContinuousFusedActor`) ``r_t`` holds one entry per
    candidate action and ``keys.candidate_index`` names the one taken; the mean is over the candidates.

    Steps taken without the fused actor (no ``keys.redistributed_reward`` in the tensordict, e.g. the
    random rollouts of ``check_env_specs``) leave ``g`` and ``T_ψ`` unchanged.

    Args:
        t_min (float, optional): ``T_min`` of :class:`~torchrl_fusion.modules.SigmoidTemperatureSchedule`.
        t_max (float, optional): ``T_max``.
        slope (float, optional): ``m``. Defaults to 1.
        eta (float, optional): ``η``. Defaults to 0.

    Keyword Args:
        schedule (callable, optional): any map from ``g`` (a tensor) to ``T_ψ`` with an ``initial``
            attribute (the temperature at ``g = 0``), instead of ``t_min``/``t_max``/``slope``/``eta``.
        keys (FusionKeys, optional): the tensordict keys, shared with the fused actor.

    Examples:
        >>> from torchrl.envs import TransformedEnv
        >>> from torchrl.envs.utils import check_env_specs
        >>> from torchrl_fusion.testing import LineWorldEnv
        >>> env = TransformedEnv(LineWorldEnv(batch_size=[2]), DynamicTemperature(t_min=1.0, t_max=10.0))
        >>> check_env_specs(env)
        >>> env.reset()["intent_temperature"]
        tensor([[5.],
                [5.]])
    """

    def __init__(
        self,
        t_min: float | None = None,
        t_max: float | None = None,
        slope: float = 1.0,
        eta: float = 0.0,
        *,
        schedule: Callable[[torch.Tensor], torch.Tensor] | None = None,
        keys: FusionKeys | None = None,
    ) -> None:
        if schedule is None:
            if t_min is None or t_max is None:
                raise ValueError("DynamicTemperature needs t_min and t_max (or a schedule).")
            schedule = SigmoidTemperatureSchedule(t_min=t_min, t_max=t_max, slope=slope, eta=eta)
        elif t_min is not None or t_max is not None:
            raise ValueError("give either a schedule or t_min/t_max, not both.")
        if not hasattr(schedule, "initial"):
            raise ValueError(f"the schedule {schedule!r} needs an 'initial' attribute (T_ψ at g = 0).")
        self.keys = keys = keys if keys is not None else FusionKeys()
        in_keys = [keys.redistributed_reward, keys.action, keys.accumulated_intent_reward, keys.last_intent_value]
        if keys.action_mask is not None:
            in_keys.append(keys.action_mask)
        super().__init__(
            in_keys=in_keys,
            out_keys=[keys.accumulated_intent_reward, keys.intent_temperature, keys.last_intent_value],
        )
        self.schedule = schedule

    @property
    def _state_keys(self):
        return (self.keys.accumulated_intent_reward, self.keys.intent_temperature, self.keys.last_intent_value)

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        # Inside collectors ``tensordict`` holds only the "_reset" masks, so we write the reset values
        # for every row; EnvBase.reset then keeps the previous values of rows that were not reset.
        shape = (*tensordict_reset.batch_size, 1)
        device = tensordict_reset.device
        zeros = torch.zeros(shape, device=device)
        tensordict_reset.set(self.keys.accumulated_intent_reward, zeros)
        tensordict_reset.set(
            self.keys.intent_temperature, torch.full(shape, float(self.schedule.initial), device=device)
        )
        tensordict_reset.set(self.keys.last_intent_value, zeros.clone())
        return tensordict_reset

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        keys = self.keys
        shape = (*tensordict.batch_size, 1)
        g = tensordict.get(keys.accumulated_intent_reward, None)
        last_value = tensordict.get(keys.last_intent_value, None)
        if g is None:
            g = torch.zeros(shape, device=tensordict.device)
        if last_value is None:
            last_value = torch.zeros(shape, device=tensordict.device)
        rewards = tensordict.get(keys.redistributed_reward, None)
        if rewards is not None:
            # g is bookkeeping, not a differentiable quantity: never carry the intent model's graph across steps.
            rewards = rewards.detach()
            candidate = tensordict.get(keys.candidate_index, None)
            if candidate is not None:  # continuous actions: one reward per candidate, the taken one named by index
                taken = rewards.gather(-1, candidate.long().reshape(*tensordict.batch_size, 1))
            else:
                taken = self._taken(tensordict, rewards)
            mask = tensordict.get(keys.action_mask, None) if keys.action_mask is not None else None
            if mask is None:
                baseline = rewards.mean(-1, keepdim=True)
            else:
                baseline = (rewards * mask).sum(-1, keepdim=True) / mask.sum(-1, keepdim=True).clamp_min(1)
            g = g + (taken - baseline)
            last_value = last_value + taken  # = Q'_t(a_t), since r_t(a_t) = Q'_t(a_t) − Q'_{t−1}(a_{t−1})
        set_derived(next_tensordict, keys.accumulated_intent_reward, g)
        # The schedule may be a user's callable: its output takes the validated write.
        next_tensordict.set(keys.intent_temperature, self.schedule(g).to(g.dtype))
        set_derived(next_tensordict, keys.last_intent_value, last_value)
        return next_tensordict

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        shape = (*observation_spec.shape, 1)
        for key in self._state_keys:
            observation_spec[key] = Unbounded(shape=shape, dtype=torch.float32, device=observation_spec.device)
        return observation_spec

    def __repr__(self) -> str:
        return f"{type(self).__name__}(schedule={self.schedule!r})"
