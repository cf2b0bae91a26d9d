"""Fitted Q evaluation: the action values of a *given* policy, learned from stored transitions."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase, TensorDictParams, unravel_key
from tensordict.nn import TensorDictModule
from tensordict.utils import NestedKey
from torchrl.objectives import LossModule

from torchrl_fusion._checks import check_finite_float

__all__ = ["FittedQEvaluationLoss"]


class FittedQEvaluationLoss(LossModule):
    """``(Q(s, a) − [r + γ (1 − terminated) Σ_a' π(a'|s') Q̄(s', a')])²`` over stored transitions.

    The expected-SARSA target of a fixed policy ``π`` whose probabilities at the next state are stored with the
    transition (``("next", target_policy)``), so ``π`` may be anything computed beforehand — a fused policy with its
    history-dependent temperature replayed along the stored episode, a greedy policy as a one-hot, another reward's
    policy. ``Q̄`` is a delayed copy of the value network (``create_target_params``), updated with torchrl's
    :class:`~torchrl.objectives.HardUpdate` or :class:`~torchrl.objectives.SoftUpdate`. Unlike
    :class:`~torchrl.objectives.DQNLoss`, whose target is greedy in ``Q̄`` (it learns ``Q*``), this one learns
    ``Q^π`` — the value of the policy the stored probabilities describe, from data another policy collected.

    A value network may write several heads of action values per transition, ``[*B, *H, n]`` (``*B`` the
    tensordict's batch): the values of other policies or other rewards on the same features, as general value
    functions share theirs. The stored reward, ``terminated`` and target policy then hold one entry per head or
    broadcast over the heads (singleton or missing trailing dims), and each head learns its own ``Q^π`` from its own
    target.

    Args:
        value_network (TensorDictModule): reads the observation keys and writes ``action_value`` (one value per
            action, ``[*B, n]``, or ``[*B, *H, n]`` with heads), e.g. a copy of the task's Q-network to start from its
            estimate.

    Keyword Args:
        gamma (float, optional): the discount ``γ`` in [0, 1]. Defaults to 0.99.
        loss_function (str, optional): ``"l2"`` (default) or ``"smooth_l1"``.

    Examples:
        >>> from tensordict.nn import TensorDictModule
        >>> net = TensorDictModule(torch.nn.Linear(3, 2), ["observation"], ["action_value"])
        >>> loss = FittedQEvaluationLoss(net, gamma=0.9)
        >>> batch = TensorDict({"observation": torch.randn(5, 3), "action": torch.randint(2, (5,)),
        ...     "next": {"observation": torch.randn(5, 3), "reward": torch.ones(5, 1),
        ...              "terminated": torch.zeros(5, 1, dtype=torch.bool),
        ...              "target_policy": torch.full((5, 2), 0.5)}}, [5])
        >>> sorted(loss(batch).keys())
        ['loss_value', 'td_error']
        >>> heads = TensorDictModule(  # two rewards of the same policy: two heads of 2 action values
        ...     torch.nn.Sequential(torch.nn.Linear(3, 4), torch.nn.Unflatten(-1, (2, 2))), ["observation"], ["action_value"])
        >>> batch["next", "reward"] = torch.stack([torch.ones(5), torch.zeros(5)], -1)  # [*B, H]
        >>> float(FittedQEvaluationLoss(heads, gamma=0.9)(batch)["loss_value"]) > 0
        True
    """

    @dataclass
    class _AcceptedKeys:
        """Configurable tensordict keys (``loss.set_keys(reward="intent_reward")``).

        Attributes:
            action_value: the value network's output, ``[*B, n]``.
            action: the stored action's index, ``[*B]`` or ``[*B, 1]`` (integers).
            reward: the transition's reward under ``"next"``, ``[*B, 1]``.
            terminated: whether ``s'`` is terminal (no bootstrap), under ``"next"``.
            target_policy: ``π(·|s')`` under ``"next"``, ``[*B, n]`` probabilities (rows sum to 1; any row where
                ``terminated``).
        """

        action_value: NestedKey = "action_value"
        action: NestedKey = "action"
        reward: NestedKey = "reward"
        terminated: NestedKey = "terminated"
        target_policy: NestedKey = "target_policy"

    default_keys = _AcceptedKeys
    tensor_keys: _AcceptedKeys
    out_keys = ["loss_value", "td_error"]
    # Declared, as torchrl's losses declare them: convert_to_functional sets these.
    value_network: TensorDictModule
    value_network_params: TensorDictParams
    target_value_network_params: TensorDictParams

    def __init__(self, value_network, *, gamma: float = 0.99, loss_function: str = "l2") -> None:
        super().__init__()
        gamma = check_finite_float(gamma, "gamma")
        if not 0.0 <= gamma <= 1.0:
            raise ValueError(f"gamma must lie in [0, 1], got {gamma}.")
        if loss_function not in ("l2", "smooth_l1"):
            raise ValueError(f"loss_function must be 'l2' or 'smooth_l1', got {loss_function!r}.")
        self.gamma = gamma
        self.loss_function = loss_function
        self.convert_to_functional(value_network, "value_network", create_target_params=True)

    def _forward_value_estimator_keys(self, **kwargs) -> None:
        pass

    @property
    def in_keys(self):
        keys = self.tensor_keys
        observed = list(self.value_network.in_keys)
        return [
            *observed,
            keys.action,
            *[unravel_key(("next", key)) for key in observed],
            ("next", keys.reward),
            ("next", keys.terminated),
            ("next", keys.target_policy),
        ]

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        keys = self.tensor_keys
        if tensordict.batch_size.numel() == 0:
            raise ValueError("FittedQEvaluationLoss got an empty batch of transitions.")
        observed = list(self.value_network.in_keys)
        current = tensordict.select(*observed).clone(False)
        with self.value_network_params.to_module(self.value_network):
            current = self.value_network(current)  # an ensemble (vmap) returns a new tensordict
        values = current.get(keys.action_value)
        action = tensordict.get(keys.action)
        if action.dtype.is_floating_point or action.dtype == torch.bool:
            raise TypeError(
                f"FittedQEvaluationLoss reads the action at {keys.action!r} as an index; got dtype {action.dtype} "
                f"(convert one-hot actions with action.argmax(-1))."
            )
        batch = tensordict.batch_size
        if values.shape[: len(batch)] != batch or values.ndim == len(batch):
            raise ValueError(
                f"the value network writes {tuple(values.shape)} action values at {keys.action_value!r}; a batch of "
                f"{tuple(batch)} transitions needs [*B, *heads, n] (*heads possibly empty)."
            )
        heads = values.shape[len(batch) : -1]  # several value functions per transition (other policies, rewards)
        if action.numel() != batch.numel():
            raise ValueError(
                f"the stored action at {keys.action!r} has shape {tuple(action.shape)}; one index per transition "
                f"({tuple(batch)}) is needed."
            )
        action = action.reshape(*batch, *[1] * len(heads)).long().expand(values.shape[:-1])
        chosen = values.gather(-1, action.unsqueeze(-1)).squeeze(-1)

        following = tensordict.get("next").select(*observed).clone(False)
        with torch.no_grad(), self.target_value_network_params.to_module(self.value_network):
            following = self.value_network(following)
        next_values = following.get(keys.action_value)
        policy = _per_head(tensordict.get(("next", keys.target_policy)), next_values.shape, batch, trailing=1)
        if policy is None:
            raise ValueError(
                f"the stored target policy at {('next', keys.target_policy)!r} has shape "
                f"{tuple(tensordict.get(('next', keys.target_policy)).shape)}, the value network writes "
                f"{tuple(next_values.shape)} action values; they must match (or broadcast over the heads)."
            )
        terminated = _per_head(tensordict.get(("next", keys.terminated)), chosen.shape, batch)
        reward = _per_head(tensordict.get(("next", keys.reward)), chosen.shape, batch)
        for name, entry, stored in (("reward", reward, keys.reward), ("terminated", terminated, keys.terminated)):
            if entry is None:
                raise ValueError(
                    f"the stored {name} at {('next', stored)!r} has shape "
                    f"{tuple(tensordict.get(('next', stored)).shape)}; the value network learns {tuple(chosen.shape)} "
                    f"values (one per transition and head), which it must match or broadcast to."
                )
        reward = reward.to(chosen.dtype)
        # 0 · (-inf) would be NaN where an illegal action has probability 0: weigh only the actions π can take.
        expected = torch.where(policy > 0, policy * next_values, 0.0).sum(-1)
        target = reward + self.gamma * (~terminated.bool()) * expected.to(chosen.dtype)
        error = chosen - target
        if self.loss_function == "l2":
            loss = error.square().mean()
        else:
            loss = torch.nn.functional.smooth_l1_loss(chosen, target)
        return TensorDict({"loss_value": loss, "td_error": error.detach().abs().mean()}, batch_size=[])


def _per_head(entry: torch.Tensor, shape: torch.Size, batch: torch.Size, trailing: int = 0) -> torch.Tensor | None:
    """``entry`` as ``shape`` (``[*B, *H]`` plus ``trailing`` dims): reshaped where it holds one value per element
    (a ``[*B, 1]`` reward of one head), else broadcast over the heads it lacks (``[*B]``, ``[*B, 1]``, ``[*B, 1, R]``
    …, its dims aligned on the batch's); ``None`` where neither fits."""
    if entry.numel() == shape.numel() and entry.shape[: len(batch)] == batch:
        return entry.reshape(shape)
    if entry.shape[: len(batch)] != batch or entry.ndim > len(shape):
        return None
    core = len(shape) - trailing  # align the heads on the left, the trailing (action) dims on the right
    body, tail = entry.shape[: entry.ndim - trailing], entry.shape[entry.ndim - trailing :]
    aligned = entry.reshape(*body, *[1] * (core - len(body)), *tail)
    try:
        return aligned.expand(shape)
    except RuntimeError:
        return None
