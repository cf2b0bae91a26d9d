"""What the fusion's transforms share: reading the entry of the action the env was stepped with."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.envs.transforms import Transform

from torchrl_fusion.modules.actions import action_space_name, take_along_action


class TakenActionTransform(Transform):
    """A transform that reads, after each step, the entry of a per-action tensor at the action taken (``self.keys``
    is the :class:`~torchrl_fusion.modules.FusionKeys` shared with the fused actor)."""

    def _action_space(self) -> str:
        # Read once from the parent's action spec: building transformed specs is too slow for every step.
        space = self.__dict__.get("_action_space_name")
        if space is None:
            spec = self.parent.full_action_spec[self.keys.action] if self.parent is not None else None
            space = action_space_name(spec) if spec is not None else "categorical"
            if self.parent is not None:
                self._action_space_name = space
        return space

    def _taken(self, tensordict: TensorDictBase, values: torch.Tensor) -> torch.Tensor:
        """The entry of ``values`` (``[*batch, num_actions]``) of the action taken, ``[*batch, 1]``."""
        return take_along_action(
            values,
            tensordict.get(self.keys.action),
            self._action_space(),
            tensordict.batch_size,
            repr(self.keys.action),
            keepdim=True,
        )

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        raise NotImplementedError(
            f"{type(self).__name__} carries state across the steps of an environment; append it to a "
            f"TransformedEnv rather than calling it on a tensordict."
        )
