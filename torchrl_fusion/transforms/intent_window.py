"""Restarts the intent model every ``window`` steps: it runs on stretches as long as those it was trained on."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import Composite, Unbounded
from torchrl.envs.transforms import Transform

from torchrl_fusion.modules.keys import FusionKeys

__all__ = ["IntentWindow"]


class IntentWindow(Transform):
    """Restarts the intent model's carried state at steps ``window``, ``2·window``, … of every episode.

    An intent model trained on snippets (the paper's Pong: 50-step snippets, each scored on its own steps) has only
    seen ``window`` steps from a zero state; on a 1,000-step episode its recurrent state drifts out of that range
    and ``Q'`` with it. Measured on an earlier Pong graded intent model along DQN games: the mean ``Q'`` spread over
    actions was 0.36 on steps 0–49 and 2.5 after step 400 (``REPRODUCTION.md``, Pong). This transform makes the
    fused actor see the intent model as in training: at the first step of each window it zeroes the carried
    intent state and the last intent value ``Q'_{t−1}(a_{t−1})`` — as :class:`DynamicTemperature` does at an
    episode start — so ``Q'`` and the redistributed rewards restart. ``g(t)`` and ``T_ψ`` run on over the whole
    episode (``g`` sums ``Q'_t(a_t) − mean_a Q'_t(a)``, which does not depend on the last value).

    It keeps the position in the current window (``0 … window − 1``) as an observation entry, reset to 0 per
    sub-environment at its resets. It edits entries that the fused actor and :class:`DynamicTemperature` write,
    so it must come after :class:`DynamicTemperature` in the transform stack
    (:class:`torchrl_fusion.pipeline.fusion_settings.FusionTransforms` puts it there).

    Sequence mode sees the same model when each row's ``is_init`` is also set at the window starts
    (:func:`torchrl_fusion.calibration.stored_action_values` with ``window``).

    Args:
        window (int): the steps between restarts, ``>= 1`` (the intent model's training length).

    Keyword Args:
        state_key (NestedKey, optional): the intent model's carried state (``IntentKeys.state``).
            Defaults to ``"intent_state"``.
        keys (FusionKeys, optional): the fusion keys; ``keys.last_intent_value`` is reset with the state.
        position_key (NestedKey, optional): the position in the window. Defaults to ``"intent_window_step"``.

    Examples:
        >>> from torchrl.envs import Compose, InitTracker, TransformedEnv
        >>> from torchrl.envs.utils import check_env_specs
        >>> from torchrl_fusion.testing import LineWorldEnv
        >>> from torchrl_fusion.transforms import DynamicTemperature
        >>> env = TransformedEnv(LineWorldEnv(batch_size=[2], length=9, max_steps=20),
        ...                      Compose(InitTracker(), DynamicTemperature(1.0, 10.0), IntentWindow(3)))
        >>> check_env_specs(env)
        >>> env.rollout(5)["next", "intent_window_step"].squeeze(-1)[0]
        tensor([1, 2, 0, 1, 2])
    """

    def __init__(
        self,
        window: int,
        *,
        state_key: NestedKey = "intent_state",
        keys: FusionKeys | None = None,
        position_key: NestedKey = "intent_window_step",
    ) -> None:
        if isinstance(window, bool) or not isinstance(window, int) or window < 1:
            raise ValueError(f"IntentWindow needs a whole number of steps window >= 1, got {window!r}.")
        self.keys = keys if keys is not None else FusionKeys()
        super().__init__(in_keys=[], out_keys=[position_key])
        self.window = window
        self.state_key = state_key
        self.position_key = position_key

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        # Written for every row; torchrl's partial-reset merge keeps the rows that were not reset.
        shape = (*tensordict_reset.batch_size, 1)
        tensordict_reset.set(self.position_key, torch.zeros(shape, dtype=torch.int64, device=tensordict_reset.device))
        return tensordict_reset

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        position = tensordict.get(self.position_key, None)
        if position is None:
            position = torch.zeros((*tensordict.batch_size, 1), dtype=torch.int64, device=tensordict.device)
        position = (position + 1) % self.window
        next_tensordict.set(self.position_key, position)
        restart = position == 0
        # The fused actor wrote ("next", state) into the step's input; TransformedEnv merged it into next_tensordict.
        for key in (self.state_key, self.keys.last_intent_value):
            value = next_tensordict.get(key, None)
            if value is not None:
                next_tensordict.set(key, torch.where(restart, torch.zeros((), dtype=value.dtype), value))
        return next_tensordict

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        observation_spec[self.position_key] = Unbounded(
            shape=(*observation_spec.shape, 1), dtype=torch.int64, device=observation_spec.device
        )
        return observation_spec

    def extra_repr(self) -> str:
        return f"window={self.window}"
