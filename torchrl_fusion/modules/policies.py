"""Boltzmann policies over action values, computed in log space."""

from __future__ import annotations

import functools
import math

import torch

from torchrl_fusion._checks import (
    check_action_mask,
    check_finite_tensor,
    check_positive_float,
    check_temperature_tensor,
)

__all__ = ["boltzmann_log_prob", "masked_log_softmax", "policy_entropy", "normalized_entropy"]


@functools.lru_cache(maxsize=64)
def _cached_scalar(value: float, dtype: torch.dtype, device: torch.device) -> torch.Tensor:
    return torch.tensor(value, dtype=dtype, device=device)


def scalar_like(value: float, like: torch.Tensor) -> torch.Tensor:
    """``value`` as a 0-dim tensor of ``like``'s dtype and device (cached): the same result as the Python float in an
    elementwise op with ``like``, bit for bit, without the conversion of the float that each such op makes (four
    aten calls, more than the op itself at batch 1)."""
    return _cached_scalar(float(value), like.dtype, like.device)


def _as_row_temperature(
    temperature: float | torch.Tensor, values: torch.Tensor, validate: bool
) -> torch.Tensor | float:
    if not isinstance(temperature, torch.Tensor):
        return check_positive_float(temperature, "temperature")
    if validate:
        check_temperature_tensor(temperature, "temperature")
    if temperature.ndim == 0:
        return temperature
    # Accept one temperature per row, as [*batch] or [*batch, 1].
    if temperature.shape[-1] != 1 or temperature.ndim != values.ndim:
        temperature = temperature.unsqueeze(-1)
    # Broadcasting checked on the shapes in Python: torch.broadcast_shapes costs more than the whole softmax at batch 1.
    if not all(t == v or t == 1 or v == 1 for t, v in zip(reversed(temperature.shape), reversed(values.shape))):
        raise ValueError(
            f"temperature of shape {tuple(temperature.shape)} does not broadcast against action values "
            f"of shape {tuple(values.shape)}; give a float, one value per row ([*batch] or [*batch, 1])."
        )
    return temperature if temperature.dtype == values.dtype else temperature.to(values.dtype)


def boltzmann_log_prob(
    action_values: torch.Tensor,
    temperature: float | torch.Tensor,
    action_mask: torch.Tensor | None = None,
    *,
    validate: bool = True,
) -> torch.Tensor:
    """Log-probabilities of the Boltzmann policy ``softmax(Q / T)`` (paper Eq. 2 and 3).

    Computed as ``log_softmax(Q / T)``, so it stays finite for ``|Q / T|`` up to at least ``1e6``; where ``Q / T``
    overflows for finite ``Q`` (e.g. ``Q = ±3e38``), as ``log_softmax((Q − max_a Q) / T)``, the same policy.
    Illegal actions get log-probability ``-inf`` (probability exactly 0).

    Args:
        action_values (torch.Tensor): action values ``Q(s, ·)`` of shape ``[*batch, num_actions]``.
        temperature (float or torch.Tensor): ``T > 0``; a float, or one temperature per row
            of shape ``[*batch]`` or ``[*batch, 1]``.
        action_mask (torch.Tensor, optional): boolean ``[*batch, num_actions]``, ``True`` where the
            action is legal. Every row needs at least one legal action.

    Keyword Args:
        validate (bool, optional): check for NaN/Inf values, non-positive temperatures and empty
            masks and raise a ``ValueError`` naming the problem. Defaults to ``True``.

    Returns:
        log-probabilities of shape ``[*batch, num_actions]``.

    Examples:
        >>> q = torch.tensor([[1.0, 2.0, 3.0]])
        >>> boltzmann_log_prob(q, 1.0, torch.tensor([[True, True, False]])).exp()
        tensor([[0.2689, 0.7311, 0.0000]])
    """
    if validate:
        check_finite_tensor(action_values, "action values")
    temperature = _as_row_temperature(temperature, action_values, validate)
    if action_mask is not None and validate:
        check_action_mask(action_mask, action_values.shape[-1])
    logits = action_values / temperature
    if not bool(torch.isfinite(logits).all()):  # one reduction per step; the rows are found only when one overflows
        # Finite Q whose Q / T overflows (|Q| near the float range, or a tiny T): the same policy from
        # (Q − max_a Q) / T, whose best legal action has logit 0; the others may underflow to −inf (probability 0).
        overflow = ~torch.isfinite(logits).all(-1, keepdim=True)
        legal = action_values if action_mask is None else action_values.masked_fill(~action_mask, -math.inf)
        shifted = (action_values - legal.amax(-1, keepdim=True)) / temperature
        logits = torch.where(overflow, shifted, logits)
    return masked_log_softmax(logits, action_mask)


def masked_log_softmax(logits: torch.Tensor, action_mask: torch.Tensor | None = None) -> torch.Tensor:
    """``log_softmax`` over the last dimension with illegal actions at ``-inf`` (probability exactly 0).

    Examples:
        >>> masked_log_softmax(torch.zeros(1, 3), torch.tensor([[True, True, False]])).exp()
        tensor([[0.5000, 0.5000, 0.0000]])
    """
    if action_mask is not None:
        logits = logits.masked_fill(~action_mask, -math.inf)
    return torch.log_softmax(logits, dim=-1)


def policy_entropy(log_prob: torch.Tensor) -> torch.Tensor:
    """Entropy (nats) of the categorical distributions given by ``log_prob`` over the last dimension.

    Actions with probability 0 (log-probability ``-inf``, e.g. masked) contribute 0.
    """
    p_log_p = torch.where(torch.isneginf(log_prob), 0.0, log_prob.exp() * log_prob)
    return -p_log_p.sum(-1)


def normalized_entropy(log_prob: torch.Tensor) -> torch.Tensor:
    """Entropy divided by its maximum ``log(#actions with non-zero probability)``, in ``[0, 1]``.

    A distribution with a single possible action has normalised entropy 0.
    """
    support = (~torch.isneginf(log_prob)).sum(-1).to(log_prob.dtype)
    max_entropy = support.log()
    entropy = policy_entropy(log_prob)
    return torch.where(support > 1, entropy / max_entropy.clamp_min(1e-12), torch.zeros_like(entropy)).clamp(0.0, 1.0)
