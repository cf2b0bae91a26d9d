"""Input validation shared by the modules and transforms.

Every check raises a :class:`ValueError` whose message names the argument, the offending value
and what is allowed, so that a bad configuration fails at the line that caused it.
"""

from __future__ import annotations

import inspect
import math
import typing

import torch


def check_positive_float(value: float, name: str) -> float:
    """Returns ``float(value)`` if it is finite and strictly positive, raises ``ValueError`` otherwise."""
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a positive number, got {value!r}.") from None
    if not math.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}.")
    return value


def check_finite_float(value: float, name: str) -> float:
    """Returns ``float(value)`` if it is finite, raises ``ValueError`` otherwise."""
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a finite number, got {value!r}.") from None
    if not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}.")
    return value


def check_finite_tensor(tensor: torch.Tensor, name: str) -> None:
    """Raises ``ValueError`` naming the first non-finite entry of ``tensor`` (a ``TypeError`` if it does not hold
    real numbers: a boolean or complex tensor is no action value)."""
    if tensor.dtype == torch.bool or tensor.is_complex():
        raise TypeError(f"{name} must hold real numbers, got a {tensor.dtype} tensor of shape {tuple(tensor.shape)}.")
    bad = ~torch.isfinite(tensor)
    if bad.any():
        index = tuple(int(i) for i in bad.nonzero()[0])
        raise ValueError(
            f"{name} contains a non-finite value ({tensor[index].item()}) at index {index}; "
            f"a NaN or Inf here would make the greedy action arbitrary."
        )


def check_temperature_tensor(temperature: torch.Tensor, name: str) -> None:
    """Raises ``ValueError`` if any temperature is non-finite or not strictly positive."""
    bad = ~(torch.isfinite(temperature) & (temperature > 0))
    if bad.any():
        index = tuple(int(i) for i in bad.nonzero()[0])
        raise ValueError(f"{name} must be finite and > 0 everywhere, got {temperature[index].item()} at index {index}.")


def check_action_mask(mask: torch.Tensor, num_actions: int, name: str = "action_mask") -> torch.Tensor:
    """Checks that ``mask`` is a boolean mask over ``num_actions`` actions with a legal action in every row."""
    if mask.dtype != torch.bool:
        raise ValueError(f"{name} must be a boolean tensor, got dtype {mask.dtype}.")
    if mask.shape[-1] != num_actions:
        raise ValueError(
            f"{name} has {mask.shape[-1]} entries in its last dimension (shape {tuple(mask.shape)}) "
            f"but the action values have {num_actions} actions."
        )
    empty = ~mask.any(-1)
    if empty.any():
        index = tuple(int(i) for i in empty.nonzero()[0])
        raise ValueError(f"{name} has no legal action in row {index} (shape {tuple(mask.shape)}).")
    return mask


def builds(target, kinds: tuple) -> bool:
    """Whether ``target`` is a class among ``kinds`` (subclasses included) or a Python function annotated to return
    one.

    Examples:
        >>> def make() -> torch.nn.Linear:
        ...     return torch.nn.Linear(1, 1)
        >>> builds(make, (torch.nn.Module,)), builds(torch.nn.Linear, (torch.nn.Module,)), builds(open, (object,))
        (True, True, False)
    """
    if inspect.isclass(target):
        return issubclass(target, kinds)
    if inspect.isfunction(target) or inspect.ismethod(target):
        try:
            result = typing.get_type_hints(target).get("return")
        except Exception:  # an annotation that does not resolve: treat as none
            return False
        return inspect.isclass(result) and issubclass(result, kinds)
    return False
