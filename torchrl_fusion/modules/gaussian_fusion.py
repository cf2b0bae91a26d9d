"""Policy fusion for Gaussian policies over continuous actions: tempering and the closed-form geometric fusion.

Every policy here is a tanh-squashed Gaussian, as torchrl's SAC actor (``ProbabilisticActor`` with ``TanhNormal``)
is: ``a = mid + half · tanh(u)``, ``u ~ N(loc, scale²)``, with ``mid``/``half`` from the action spec's bounds. Fusion
acts on the pre-tanh ``u``, so every fused action lies inside the bounds.

Tempering a Gaussian scales its covariance, ``N(μ, Σ)^{1/T} ∝ N(μ, TΣ)``, and the geometric fusion of Eq. 5 of two
Gaussians is a Gaussian: precision ``½(Σ_φ⁻¹/T_φ + Σ_ψ⁻¹/T_ψ)``, mean precision-weighted
(:func:`geometric_gaussian_fusion`, :class:`GaussianPolicyFusion`). An intent that is not Gaussian (a Boltzmann
policy over ``Q'(s, a)``) is fused by sampling: :mod:`torchrl_fusion.modules.sampled_fusion`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from tensordict.utils import NestedKey

from torchrl_fusion._checks import check_finite_tensor, check_positive_float, check_temperature_tensor
from torchrl_fusion.modules.keys import FusionKeys

__all__ = [
    "ContinuousFusionKeys",
    "tempered_gaussian",
    "geometric_gaussian_fusion",
    "squash_action",
    "GaussianPolicyFusion",
]


@dataclass(frozen=True)
class ContinuousFusionKeys(FusionKeys):
    """:class:`~torchrl_fusion.modules.FusionKeys` plus the entries of continuous-action fusion.

    Attributes:
        loc: the task policy's pre-tanh mean ``μ_φ``, ``[*batch, d]`` (written by the SAC actor's module).
        scale: the task policy's pre-tanh standard deviation ``σ_φ > 0``, ``[*batch, d]``.
        intent_loc, intent_scale: a Gaussian intent policy's pre-tanh mean and standard deviation
            (:class:`GaussianPolicyFusion`).
        fused_loc, fused_scale: the fused Gaussian (written by :class:`GaussianPolicyFusion`; a ``ProbabilisticActor``
            with ``TanhNormal`` reads them).
        candidate_actions: candidate actions ``[*batch, K, d]`` in the env's bounds (written by :class:`CandidateSampler`).
        candidate_pre_tanh: the same candidates before the squashing, ``[*batch, K, d]``.
    """

    action_mask: NestedKey | None = None
    loc: NestedKey = "loc"
    scale: NestedKey = "scale"
    intent_loc: NestedKey = "intent_loc"
    intent_scale: NestedKey = "intent_scale"
    fused_loc: NestedKey = "fused_loc"
    fused_scale: NestedKey = "fused_scale"
    candidate_actions: NestedKey = "candidate_actions"
    candidate_pre_tanh: NestedKey = "candidate_pre_tanh"


def _check_gaussian(loc: torch.Tensor, scale: torch.Tensor, loc_name: str, scale_name: str) -> None:
    check_finite_tensor(loc, loc_name)
    check_finite_tensor(scale, scale_name)
    if loc.shape != scale.shape:
        raise ValueError(
            f"{loc_name} {tuple(loc.shape)} and {scale_name} {tuple(scale.shape)} must have the same shape."
        )
    if bool((scale <= 0).any()):
        raise ValueError(f"{scale_name} must be > 0 everywhere, got min {scale.min().item():.4g}.")


def _row_temperature(temperature: float | torch.Tensor, like: torch.Tensor, name: str) -> float | torch.Tensor:
    """A float, or one temperature per row (``[*batch]`` or ``[*batch, 1]``) broadcast over the action dims."""
    if not isinstance(temperature, torch.Tensor):
        return check_positive_float(temperature, name)
    check_temperature_tensor(temperature, name)
    if temperature.ndim and temperature.shape[-1] != 1:
        temperature = temperature.unsqueeze(-1)
    return temperature.to(like.dtype)


def tempered_gaussian(
    loc: torch.Tensor, scale: torch.Tensor, temperature: float | torch.Tensor, name: str = "Gaussian"
) -> tuple[torch.Tensor, torch.Tensor]:
    """``N(μ, σ²)^{1/T}``, normalised: ``N(μ, Tσ²)``, returned as ``(loc, scale)`` (the scale times ``√T``).

    ``name`` names the policy in the error raised for a NaN, a scale ``<= 0`` or a temperature that is not ``> 0``.
    """
    _check_gaussian(loc, scale, f"{name} loc", f"{name} scale")
    temperature = _row_temperature(temperature, scale, f"{name} temperature")
    return loc, scale * (temperature**0.5 if isinstance(temperature, torch.Tensor) else math.sqrt(temperature))


def geometric_gaussian_fusion(
    task_loc: torch.Tensor,
    task_scale: torch.Tensor,
    task_temperature: float | torch.Tensor,
    intent_loc: torch.Tensor,
    intent_scale: torch.Tensor,
    intent_temperature: float | torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor]:
    """The geometric fusion (Eq. 5) of two tempered diagonal Gaussians, in closed form.

    ``sqrt(N(μ_φ, T_φσ_φ²) · N(μ_ψ, T_ψσ_ψ²))`` normalised is ``N(μ_f, σ_f²)`` with precision
    ``1/σ_f² = ½(1/(T_φσ_φ²) + 1/(T_ψσ_ψ²))`` and mean ``μ_f = σ_f² · ½(μ_φ/(T_φσ_φ²) + μ_ψ/(T_ψσ_ψ²))``. It returns
    ``N(μ, Tσ²)`` itself for two equal policies at equal temperatures (Lemma 1).

    Examples:
        >>> loc, scale = geometric_gaussian_fusion(torch.zeros(1), torch.ones(1), 1.0, torch.full((1,), 2.0), torch.ones(1), 1.0)
        >>> loc, scale
        (tensor([1.]), tensor([1.]))
    """
    task_loc, task_scale = tempered_gaussian(task_loc, task_scale, task_temperature, "task policy")
    intent_loc, intent_scale = tempered_gaussian(intent_loc, intent_scale, intent_temperature, "intent policy")
    if task_loc.shape != intent_loc.shape:
        raise ValueError(
            f"task and intent Gaussians must have the same shape, got {tuple(task_loc.shape)} and "
            f"{tuple(intent_loc.shape)}."
        )
    task_precision, intent_precision = task_scale.pow(-2), intent_scale.pow(-2)
    precision = 0.5 * (task_precision + intent_precision)
    loc = 0.5 * (task_precision * task_loc + intent_precision * intent_loc) / precision
    return loc, precision.rsqrt()


def squash_action(pre_tanh: torch.Tensor, low: torch.Tensor, high: torch.Tensor) -> torch.Tensor:
    """``(high + low)/2 + (high − low)/2 · tanh(u)``, TanhNormal's map from the pre-tanh ``u`` to the action."""
    return (high + low) / 2 + (high - low) / 2 * torch.tanh(pre_tanh)


class GaussianPolicyFusion(TensorDictModuleBase):
    """Fuses a Gaussian task policy and a Gaussian intent policy in closed form (:func:`geometric_gaussian_fusion`).

    Reads ``keys.loc``/``keys.scale`` (task, pre-tanh), ``keys.intent_loc``/``keys.intent_scale`` and, for dynamic
    fusion, ``keys.intent_temperature``; writes ``keys.fused_loc``/``keys.fused_scale``. Put a torchrl
    ``ProbabilisticActor`` with ``TanhNormal`` reading them after it: its deterministic mode is then the fused mode
    (``tanh`` of the fused mean), its samples stay inside the bounds.

    Args:
        task_temperature (float): ``T_φ > 0``.

    Keyword Args:
        intent_temperature (float, optional): a fixed ``T_ψ`` (static fusion); ``None`` (default) reads it per row.
        keys (ContinuousFusionKeys, optional): tensordict keys.

    Examples:
        >>> from tensordict import TensorDict
        >>> fusion = GaussianPolicyFusion(1.0, intent_temperature=1.0)
        >>> td = TensorDict({"loc": torch.zeros(2, 1), "scale": torch.ones(2, 1), "intent_loc": torch.full((2, 1), 2.0),
        ...                  "intent_scale": torch.ones(2, 1)}, [2])
        >>> fusion(td)["fused_loc"]
        tensor([[1.],
                [1.]])
    """

    def __init__(
        self,
        task_temperature: float,
        *,
        intent_temperature: float | None = None,
        keys: ContinuousFusionKeys | None = None,
    ) -> None:
        super().__init__()
        self.keys = keys = keys if keys is not None else ContinuousFusionKeys()
        self.task_temperature = check_positive_float(task_temperature, "task_temperature")
        self.intent_temperature = (
            None if intent_temperature is None else check_positive_float(intent_temperature, "intent_temperature")
        )
        self.in_keys = [keys.loc, keys.scale, keys.intent_loc, keys.intent_scale]
        if self.intent_temperature is None:
            self.in_keys.append(keys.intent_temperature)
        self.out_keys = [keys.fused_loc, keys.fused_scale]

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        keys = self.keys
        intent_temperature = self.intent_temperature
        if intent_temperature is None:
            intent_temperature = _dynamic_temperature(tensordict, keys)
        loc, scale = geometric_gaussian_fusion(
            tensordict.get(keys.loc),
            tensordict.get(keys.scale),
            self.task_temperature,
            tensordict.get(keys.intent_loc),
            tensordict.get(keys.intent_scale),
            intent_temperature,
        )
        tensordict.set(keys.fused_loc, loc)
        tensordict.set(keys.fused_scale, scale)
        return tensordict


def _dynamic_temperature(tensordict: TensorDictBase, keys: FusionKeys) -> torch.Tensor:
    temperature = tensordict.get(keys.intent_temperature, None)
    if temperature is None:
        raise KeyError(
            f"dynamic fusion reads T_ψ from {keys.intent_temperature!r}, which is not in the tensordict; wrap the env "
            f"with torchrl_fusion.transforms.DynamicTemperature, or pass intent_temperature=<float> for static fusion."
        )
    return temperature
