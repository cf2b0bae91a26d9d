"""Discrete action encodings: categorical indices or one-hot vectors."""

from __future__ import annotations

import functools

import torch
from torchrl.data import OneHot, TensorSpec

__all__ = ["ACTION_SPACES", "action_space_name", "action_to_index", "index_to_action", "take_along_action"]

ACTION_SPACES = ("categorical", "one_hot")


def action_space_name(action_space: str | TensorSpec) -> str:
    """``"categorical"`` or ``"one_hot"``, from a name or from an action spec."""
    if isinstance(action_space, TensorSpec):
        return "one_hot" if isinstance(action_space, OneHot) else "categorical"
    if action_space not in ACTION_SPACES:
        raise ValueError(f"action_space must be one of {ACTION_SPACES} or a TensorSpec, got {action_space!r}.")
    return action_space


def action_to_index(
    action: torch.Tensor,
    action_space: str,
    batch_shape: torch.Size,
    num_actions: int,
    name: str = "action",
    *,
    check_range: bool = True,
) -> torch.Tensor:
    """Action indices of shape ``batch_shape`` (long), checked to lie in ``[0, num_actions)``.

    A mismatch between the expected encoding and the action found (an index where a one-hot vector is expected, or
    the reverse) is an error that says which ``action_space`` to pass. ``check_range=False`` leaves out the range
    check of categorical indices (two host synchronisations) for a caller whose next op refuses an index out of
    range itself (``gather``), and which then calls again with the check to name the problem; a one-hot action's
    index is in range by construction.
    """
    if action_space == "one_hot":
        if action.shape != (*batch_shape, num_actions):
            raise ValueError(
                f"{name} of shape {tuple(action.shape)} is not one-hot over {num_actions} actions for the batch shape "
                f"{tuple(batch_shape)}, but the env's action is one-hot. If it holds categorical indices, the actor and "
                f"the env disagree on the encoding: build the actor (FusedActor, IntentLSTM) with "
                f"action_space=env.action_spec (or 'one_hot'), or give the env a categorical action "
                f"(torchrl's GymEnv(..., categorical_action_encoding=True))."
            )
        # argmax reads a bool as its bytes (a view, no copy); it refuses bool itself.
        return (action.view(torch.uint8) if action.dtype == torch.bool else action).argmax(-1)
    index = action.to(torch.long)
    if index.shape != batch_shape:
        if index.shape == (*batch_shape, num_actions) and num_actions > 1:
            raise ValueError(
                f"{name} of shape {tuple(action.shape)} looks one-hot but categorical indices are expected; pass "
                f"action_space='one_hot' (or the env's action spec, action_space=env.action_spec) to the module that "
                f"reads it."
            )
        if index.numel() != batch_shape.numel():
            raise ValueError(
                f"categorical {name} of shape {tuple(action.shape)} does not match the batch shape {tuple(batch_shape)}."
            )
        index = index.reshape(batch_shape)
    if check_range and index.numel() and (index.min() < 0 or index.max() >= num_actions):
        bad = index[(index < 0) | (index >= num_actions)][0].item()
        raise ValueError(f"{name} index {bad} is out of range for {num_actions} actions.")
    return index


def take_along_action(
    values: torch.Tensor,
    action: torch.Tensor,
    action_space: str,
    batch_shape: torch.Size,
    name: str = "action",
    *,
    dim: int = -1,
    keepdim: bool = False,
) -> torch.Tensor:
    """The entry of ``values`` of the action taken, along the action dimension ``dim`` (``values`` is
    ``[*batch_shape, num_actions, *rest]`` for ``dim=-1 - len(rest)``).

    The per-step form of :func:`action_to_index` followed by ``gather``: on the CPU the index range is checked by
    ``gather`` itself, and only when it refuses is the action checked again to name the problem (an index out of
    range); on an accelerator, where an index out of range is a device-side assert rather than an error, it is
    checked first.

    Examples:
        >>> take_along_action(torch.tensor([[1.0, 2.0, 3.0]]), torch.tensor([2]), "categorical", torch.Size([1]))
        tensor([3.])
    """
    dim = dim % values.ndim
    on_cpu = values.device.type == "cpu"
    index = action_to_index(action, action_space, batch_shape, values.shape[dim], name, check_range=not on_cpu)
    rest = values.shape[dim + 1 :]
    index = index.reshape(*index.shape, 1, *(1 for _ in rest)).expand(*index.shape, 1, *rest)
    try:
        taken = values.gather(dim, index)
    except RuntimeError:
        action_to_index(action, action_space, batch_shape, values.shape[dim], name)  # raises, naming the index
        raise
    return taken if keepdim else taken.squeeze(dim)


@functools.lru_cache(maxsize=16)
def _action_range(num_actions: int, device: torch.device) -> torch.Tensor:
    return torch.arange(num_actions, device=device)


def index_to_action(index: torch.Tensor, action_space: str, num_actions: int) -> torch.Tensor:
    """The inverse of :func:`action_to_index`: indices in ``[0, num_actions)`` in the given encoding (a one-hot
    action is bool; an index out of range would give a row without an action).

    Examples:
        >>> index_to_action(torch.tensor([2, 0]), "one_hot", 3)
        tensor([[False, False,  True],
                [ True, False, False]])
    """
    if action_space == "one_hot":
        # One comparison: F.one_hot checks the range (a host synchronisation) and needs a cast to bool.
        return index.unsqueeze(-1) == _action_range(num_actions, index.device)
    return index
