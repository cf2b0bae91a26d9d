"""Fusion operators: combine the task policy and the intent policy into one policy.

Every operator maps two batches of log-probabilities ``[*batch, num_actions]`` (and an optional
boolean action mask) to the fused policy's normalised log-probabilities; illegal actions get
``-inf``. Operators are looked up by name in :data:`FUSION_OPERATORS`, so a new one plugs into
:class:`~torchrl_fusion.modules.FusedActor` without touching the actor::

    >>> @register_fusion_operator("task_heavy")
    ... class TaskHeavyFusion(FusionOperator):
    ...     def fuse(self, task_log_prob, intent_log_prob):
    ...         return 0.75 * task_log_prob + 0.25 * intent_log_prob
    >>> make_fusion_operator("task_heavy")
    TaskHeavyFusion()

``fuse`` only has to return unnormalised log-weights; :meth:`FusionOperator.forward` applies the
mask and normalises.
"""

from __future__ import annotations

import math
from typing import Callable

import torch
from torch import nn

from torchrl_fusion._checks import check_finite_float
from torchrl_fusion.modules.policies import normalized_entropy, policy_entropy, scalar_like

__all__ = [
    "FUSION_OPERATORS",
    "FusionOperator",
    "GeometricFusion",
    "ProductFusion",
    "MixtureFusion",
    "EntropyThresholdFusion",
    "EntropyWeightedFusion",
    "TaskOnlyFusion",
    "IntentOnlyFusion",
    "register_fusion_operator",
    "make_fusion_operator",
]

FUSION_OPERATORS: dict[str, type[FusionOperator]] = {}
"""Registry of fusion operators by name; filled by :func:`register_fusion_operator`."""


def register_fusion_operator(name: str) -> Callable[[type[FusionOperator]], type[FusionOperator]]:
    """Class decorator that registers a :class:`FusionOperator` subclass under ``name``."""

    def decorator(cls: type[FusionOperator]) -> type[FusionOperator]:
        if not (isinstance(cls, type) and issubclass(cls, FusionOperator)):
            raise TypeError(f"register_fusion_operator({name!r}) expects a FusionOperator subclass, got {cls!r}.")
        if name in FUSION_OPERATORS and FUSION_OPERATORS[name] is not cls:
            raise ValueError(f"a fusion operator named {name!r} is already registered ({FUSION_OPERATORS[name]!r}).")
        FUSION_OPERATORS[name] = cls
        cls.name = name
        return cls

    return decorator


def make_fusion_operator(fusion: str | FusionOperator, **kwargs) -> FusionOperator:
    """Returns the operator registered as ``fusion`` built with ``kwargs`` (or ``fusion`` itself if it is one)."""
    if isinstance(fusion, FusionOperator):
        if kwargs:
            raise ValueError(
                f"fusion keyword arguments {sorted(kwargs)} given with an already built operator {fusion!r}."
            )
        return fusion
    if fusion not in FUSION_OPERATORS:
        raise ValueError(f"unknown fusion operator {fusion!r}; registered operators: {sorted(FUSION_OPERATORS)}.")
    return FUSION_OPERATORS[fusion](**kwargs)


class FusionOperator(nn.Module):
    """Base class of fusion operators.

    Subclasses implement :meth:`fuse`, which returns the fused policy's log-weights, normalised or
    not. :meth:`forward` masks illegal actions and normalises, so every operator returns proper
    log-probabilities.
    """

    name: str = "custom"
    #: ``True`` when :meth:`fuse` gives ``-inf`` wherever both inputs are ``-inf`` (every built-in operator): then
    #: masked inputs need no second mask. A subclass that smooths or shifts log-weights leaves it ``False``.
    keeps_masked_actions: bool = False

    def fuse(self, task_log_prob: torch.Tensor, intent_log_prob: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError

    def forward(
        self,
        task_log_prob: torch.Tensor,
        intent_log_prob: torch.Tensor,
        action_mask: torch.Tensor | None = None,
        *,
        illegal: torch.Tensor | None = None,
        inputs_masked: bool = False,
    ) -> torch.Tensor:
        """Fuses two policies given as log-probabilities of shape ``[*batch, num_actions]``.

        Args:
            task_log_prob (torch.Tensor): ``log π_φ``.
            intent_log_prob (torch.Tensor): ``log π_ψ``.
            action_mask (torch.Tensor, optional): boolean, ``True`` where the action is legal.

        Keyword Args:
            illegal (torch.Tensor, optional): ``~action_mask``, when the caller has it already (one negation per
                step instead of one per use).
            inputs_masked (bool, optional): both inputs are already ``-inf`` on the illegal actions; an operator
                that :attr:`keeps_masked_actions` then skips the mask. Defaults to ``False``.

        Returns:
            the fused policy's normalised log-probabilities, ``-inf`` on illegal actions.
        """
        if task_log_prob.shape != intent_log_prob.shape:
            raise ValueError(
                f"task and intent log-probabilities must have the same shape, got "
                f"{tuple(task_log_prob.shape)} and {tuple(intent_log_prob.shape)}."
            )
        log_weights = self.fuse(task_log_prob, intent_log_prob)
        if action_mask is not None and not (inputs_masked and self.keeps_masked_actions):
            log_weights = log_weights.masked_fill(~action_mask if illegal is None else illegal, -math.inf)
        return torch.log_softmax(log_weights, dim=-1)

    def extra_repr(self) -> str:
        return ""


@register_fusion_operator("geometric")
class GeometricFusion(FusionOperator):
    """The paper's fusion (Eq. 5): ``π_f ∝ sqrt(π_φ · π_ψ)``, the normalised geometric mean.

    It acts on the common support of both policies and returns ``π_φ`` itself when ``π_φ = π_ψ``
    (Lemma 1).
    """

    keeps_masked_actions = True

    def fuse(self, task_log_prob, intent_log_prob):
        both = task_log_prob + intent_log_prob
        return both * scalar_like(0.5, both)


@register_fusion_operator("product")
class ProductFusion(FusionOperator):
    """Product fusion ``π_f ∝ π_φ · π_ψ`` (Sestini et al.); not invariant for identical policies (Lemma 2)."""

    keeps_masked_actions = True

    def fuse(self, task_log_prob, intent_log_prob):
        return task_log_prob + intent_log_prob


@register_fusion_operator("mixture")
class MixtureFusion(FusionOperator):
    """Mixture fusion ``π_f = (π_φ + π_ψ) / 2`` (Sestini et al.); acts on the union of the supports."""

    keeps_masked_actions = True

    def fuse(self, task_log_prob, intent_log_prob):
        return torch.logaddexp(task_log_prob, intent_log_prob) - math.log(2.0)


@register_fusion_operator("entropy_threshold")
class EntropyThresholdFusion(FusionOperator):
    """Entropy-threshold fusion (paper appendix D, after Sestini et al.).

    Per state, follows the intent policy if ``H(π_ψ) < H(π_φ) + ε`` and the task policy otherwise;
    the fused policy is the followed policy. Entropies are in nats.

    Args:
        epsilon (float, optional): the margin ``ε``. Defaults to ``0.05``.
    """

    keeps_masked_actions = True

    def __init__(self, epsilon: float = 0.05) -> None:
        super().__init__()
        self.epsilon = check_finite_float(epsilon, "epsilon")

    def fuse(self, task_log_prob, intent_log_prob):
        follow_intent = policy_entropy(intent_log_prob) < policy_entropy(task_log_prob) + self.epsilon
        return torch.where(follow_intent.unsqueeze(-1), intent_log_prob, task_log_prob)

    def extra_repr(self) -> str:
        return f"epsilon={self.epsilon}"


@register_fusion_operator("entropy_weighted")
class EntropyWeightedFusion(FusionOperator):
    """Entropy-weighted fusion (paper appendix D, after Sestini et al.).

    ``π_f = H* · π_φ + (1 − H*) · π_ψ`` with ``H* = min(H(π_φ), H(π_ψ))``. So that the weights
    form a convex combination for any number of actions, entropies are normalised by their maximum,
    ``log(#legal actions)``, putting ``H*`` in ``[0, 1]`` (the paper leaves the scale implicit).
    """

    keeps_masked_actions = True

    def fuse(self, task_log_prob, intent_log_prob):
        weight = torch.minimum(normalized_entropy(task_log_prob), normalized_entropy(intent_log_prob)).unsqueeze(-1)
        # log(w·p + (1−w)·q) without leaving log space; log(0) = -inf is handled by logaddexp.
        return torch.logaddexp(weight.log() + task_log_prob, torch.log1p(-weight) + intent_log_prob)


@register_fusion_operator("task")
class TaskOnlyFusion(FusionOperator):
    """Ignores the intent policy: the DQN baseline as a configuration of the fused actor."""

    keeps_masked_actions = True

    def fuse(self, task_log_prob, intent_log_prob):
        return task_log_prob


@register_fusion_operator("intent")
class IntentOnlyFusion(FusionOperator):
    """Ignores the task policy: the RUDDER baseline as a configuration of the fused actor."""

    keeps_masked_actions = True

    def fuse(self, task_log_prob, intent_log_prob):
        return intent_log_prob
