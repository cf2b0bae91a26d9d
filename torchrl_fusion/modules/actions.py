"""Discrete action encodings: categorical indices or one-hot vectors."""

from __future__ import annotations

import torch
from torchrl.data import OneHot, TensorSpec

__all__ = ["ACTION_SPACES", "action_space_name", "action_to_index", "index_to_action"]

ACTION_SPACES = ("categorical", "one_hot")


def action_space_name(action_space: str | TensorSpec) -> str:
    """``"categorical"`` or ``"one_hot"``, from a name or from an action spec."""
    if isinstance(action_space, TensorSpec):
        return "one_hot" if isinstance(action_space, OneHot) else "categorical"
    if action_space not in ACTION_SPACES:
        raise ValueError(f"action_space must be one of {ACTION_SPACES} or a TensorSpec, got {action_space!r}.")
    return action_space


def action_to_index(
    action: torch.Tensor, action_space: str, batch_shape: torch.Size, num_actions: int, name: str = "action"
) -> torch.Tensor:
    """Action indices of shape ``batch_shape`` (long), checked to lie in ``[0, num_actions)``.

    A mismatch between the expected encoding and the action found (an index where a one-hot vector is expected, or
    the reverse) is an error that says which ``action_space`` to pass.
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
        index = action.to(torch.long).argmax(-1)
    else:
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
    if index.numel() and (index.min() < 0 or index.max() >= num_actions):
        bad = index[(index < 0) | (index >= num_actions)][0].item()
        raise ValueError(f"{name} index {bad} is out of range for {num_actions} actions.")
    return index


def index_to_action(index: torch.Tensor, action_space: str, num_actions: int) -> torch.Tensor:
    """The inverse of :func:`action_to_index`: indices in the given encoding."""
    if action_space == "one_hot":
        return torch.nn.functional.one_hot(index, num_actions).to(torch.bool)
    return index
