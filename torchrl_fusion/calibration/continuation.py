"""An intent value that accounts for what the task policy does next: ``Q'`` evaluated under the task policy.

RUDDER's ``Q'_t(a)`` says how an action changed the predicted score *in the stored episodes*, where the behaviour that
followed was the ε-greedy task run's. Under fusion, what follows an action is the task policy's own reaction to it,
and the two can disagree: on CartPole the intent model learned "push right" in every state (in the stored episodes
pushes right went with a cart on the right), while under fusion each forced push tilts the pole and the DQN's
recovery carries the cart left (``examples/cartpole_wish/diagnose.py``). The continuation value re-evaluates the
intent model's redistributed reward ``r'_t(a_t) = Q'_t(a_t) − mean_a Q'_t(a)`` under the task's greedy policy by fitted
Q evaluation: ``Q'_π(s, a) = r'(s, a) + γ Σ_a' π_task(a'|s') Q'_π(s', a')`` — an action is worth what it and the task
policy's continuation after it collect of the wish.
"""

from __future__ import annotations

import copy

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from torchrl_fusion.calibration.least_squares import _output_layer
from torchrl_fusion.calibration.policy_value import fitted_policy_value
from torchrl_fusion.calibration.prediction import shifted_intent_reward
from torchrl_fusion.calibration.stored_values import stored_action_values
from torchrl_fusion.calibration.transitions import greedy_probabilities
from torchrl_fusion.modules.actions import action_to_index
from torchrl_fusion.modules.keys import FusionKeys

__all__ = ["ContinuationIntent", "fit_continuation_intent"]


class ContinuationIntent(TensorDictModuleBase):
    """A feed-forward intent module: ``network`` maps the observation keys to ``Q'_π(s, ·)``.

    It stands where an :class:`~torchrl_fusion.modules.IntentLSTM` stands in a
    :class:`~torchrl_fusion.modules.FusedActor`; it carries no state (no ``update_module``). ``keys`` and
    ``hidden_size`` are those of the recurrent model it was derived from, so the env transforms built for that one
    (its state's primer, :class:`~torchrl_fusion.transforms.IntentWindow`) still apply, unused.

    Args:
        network (torch.nn.Module): observation(s) → one value per action.
        in_keys (list): the observation keys ``network`` reads.

    Keyword Args:
        out_key (NestedKey, optional): where ``Q'`` goes. Defaults to ``"intent_action_value"``.
        keys, hidden_size: the source intent model's (for its env transforms); optional.

    Examples:
        >>> intent = ContinuationIntent(torch.nn.Linear(4, 2), ["observation"])
        >>> from tensordict import TensorDict
        >>> intent(TensorDict({"observation": torch.randn(3, 4)}, [3]))["intent_action_value"].shape
        torch.Size([3, 2])
    """

    def __init__(
        self, network: torch.nn.Module, in_keys, *, out_key="intent_action_value", keys=None, hidden_size=None
    ):
        super().__init__()
        self.network = network
        self.in_keys = list(in_keys)
        self.out_keys = [out_key]
        self.keys = keys
        self.hidden_size = hidden_size

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        values = self.network(*(tensordict.get(key) for key in self.in_keys))
        tensordict.set(self.out_keys[0], values)
        return tensordict


def fit_continuation_intent(
    episodes: TensorDictBase,
    task_module: TensorDictModuleBase,
    intent_module: TensorDictModuleBase,
    *,
    gamma: float,
    keys: FusionKeys | None = None,
    action_space: str = "categorical",
    intent_window: int | None = None,
    **fitting,
) -> ContinuationIntent:
    """Fits ``Q'_π`` — the intent model's redistributed reward evaluated under the task's greedy policy — on stored
    episodes (no environment step).

    The value network is a copy of the task's Q-network with its output layer zeroed (its features, no values yet),
    trained by :func:`~torchrl_fusion.calibration.fitted_policy_value` with ``r'_t(a_t)`` as the reward and the
    task's greedy action at ``s_{t+1}`` as the continuation.

    Args:
        episodes (TensorDictBase): ``[K, T]`` padded stored episodes (the observation keys at the step and under
            ``"next"``, ``("next", "terminated")``, the action and ``"mask"``).
        task_module (TensorDictModuleBase): the task's Q-network module (writes ``keys.action_value``).
        intent_module (TensorDictModuleBase): the trained intent model (writes ``keys.intent_action_value`` in step
            mode, as :func:`~torchrl_fusion.calibration.stored_action_values` replays it).

    Keyword Args:
        gamma (float): the continuation's discount (the task's).
        keys, action_space, intent_window: as :func:`~torchrl_fusion.calibration.calibrate_fusion`.
        **fitting: passed to :func:`~torchrl_fusion.calibration.fitted_policy_value` (``updates``, ``lr``, ``seed`` …).
    """
    keys = keys if keys is not None else FusionKeys()
    q, qi, legal, valid = stored_action_values(episodes, task_module, intent_module, keys=keys, window=intent_window)
    actions = action_to_index(episodes.get(keys.action), action_space, episodes.batch_size, q.shape[-1], "action")
    legal = legal | ~valid.unsqueeze(-1)
    reward = shifted_intent_reward(qi.double(), legal, valid, actions).to(torch.get_default_dtype())
    start = copy.deepcopy(task_module)
    with torch.no_grad():
        output = _output_layer(start)
        output.weight.zero_()
        if output.bias is not None:
            output.bias.zero_()
    _, fitted = fitted_policy_value(
        episodes, start, greedy_probabilities(q, legal), actions, valid, gamma=gamma, reward=reward, **fitting
    )
    network = fitted.module if hasattr(fitted, "module") else fitted
    return ContinuationIntent(
        network,
        fitted.in_keys,
        out_key=keys.intent_action_value,
        keys=getattr(intent_module, "keys", None),
        hidden_size=getattr(intent_module, "hidden_size", None),
    )
