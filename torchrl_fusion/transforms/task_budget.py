"""The state-carrying transform of the task-advantage budget: what is left of it, per sub-environment."""

from __future__ import annotations

import math

import torch
from tensordict import TensorDictBase
from torchrl.data import Composite, Unbounded

from torchrl_fusion.modules.keys import FusionKeys, set_derived
from torchrl_fusion.transforms._taken_action import TakenActionTransform

__all__ = ["TaskBudgetTracker"]


class TaskBudgetTracker(TakenActionTransform):
    """Carries what is left of each episode's task-advantage budget (:class:`~torchrl_fusion.modules.TaskAdvantageBudget`).

    One entry, ``keys.task_budget`` of shape ``[*batch, 1]``, is registered in the observation spec. At every reset
    it is NaN for the sub-environments being reset — the budget module then opens the episode's budget from the
    start state's task value — and the other sub-environments keep theirs (torchrl's partial-reset merge). After
    each step it keeps the budget left after the action taken, read from the actor's ``keys.task_budget_after``;
    a step taken without the budget module (no such entry, e.g. ``check_env_specs``' random rollouts) leaves it
    unchanged.

    Keyword Args:
        keys (FusionKeys, optional): the tensordict keys, shared with the fused actor.

    Examples:
        >>> from torchrl.envs import TransformedEnv
        >>> from torchrl.envs.utils import check_env_specs
        >>> from torchrl_fusion.testing import LineWorldEnv
        >>> env = TransformedEnv(LineWorldEnv(batch_size=[2]), TaskBudgetTracker())
        >>> check_env_specs(env)
        >>> env.reset()["task_budget"]
        tensor([[nan],
                [nan]])
    """

    def __init__(self, *, keys: FusionKeys | None = None) -> None:
        self.keys = keys = keys if keys is not None else FusionKeys()
        super().__init__(in_keys=[keys.task_budget_after, keys.action, keys.task_budget], out_keys=[keys.task_budget])

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        # Written for every row: EnvBase.reset keeps the previous values of the rows that were not reset.
        shape = (*tensordict_reset.batch_size, 1)
        tensordict_reset.set(self.keys.task_budget, torch.full(shape, math.nan, device=tensordict_reset.device))
        return tensordict_reset

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        after = tensordict.get(self.keys.task_budget_after, None)
        if after is None:
            left = tensordict.get(self.keys.task_budget, None)
            if left is None:
                left = torch.full((*tensordict.batch_size, 1), math.nan, device=tensordict.device)
        else:
            left = self._taken(tensordict, after.detach()).to(torch.float32)
        set_derived(next_tensordict, self.keys.task_budget, left)
        return next_tensordict

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        shape = (*observation_spec.shape, 1)
        observation_spec[self.keys.task_budget] = Unbounded(
            shape=shape, dtype=torch.float32, device=observation_spec.device
        )
        return observation_spec

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"
