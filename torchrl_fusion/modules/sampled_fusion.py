"""Sampled policy fusion for continuous actions: an intent model that scores any action, ``Q'(s, a)``.

When the intent is a Boltzmann policy over ``Q'(s, a)``, ``π_ψ ∝ exp(Q'/T_ψ)``, the geometric fusion (Eq. 5) with the
tempered task Gaussian is ``π_f(u) ∝ N(u; μ, 2T_φΣ) · exp(Q'(s, a(u)) / (2T_ψ))`` in pre-tanh space; it is sampled by
importance resampling: ``K`` candidates from ``N(μ, 2T_φΣ)`` (:class:`CandidateSampler`), each weighted by
``exp(Q'/(2T_ψ))`` (:class:`SampledPolicyFusion`). Resampling is exact as ``K`` grows; its bias is ``O(1/K)``.
"""

from __future__ import annotations

import math

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.data import TensorSpec
from torchrl.envs.utils import ExplorationType, exploration_type

from torchrl_fusion._checks import check_finite_tensor, check_positive_float
from torchrl_fusion.modules.gaussian_fusion import (
    ContinuousFusionKeys,
    _check_gaussian,
    _dynamic_temperature,
    _row_temperature,
    squash_action,
)
from torchrl_fusion.modules.intent.continuous import action_bounds

__all__ = ["CandidateSampler", "SampledPolicyFusion"]


class CandidateSampler(TensorDictModuleBase):
    """Draws the candidate actions of :class:`SampledPolicyFusion` from the fused policy's Gaussian factor.

    Candidate 0 is the task's mode ``μ``; candidates ``1..K−1`` are drawn from ``N(μ, 2T_φσ²)`` in pre-tanh space
    (``proposal="task"``, the Gaussian factor of the geometric fusion), or uniformly from the action box
    (``proposal="uniform"``, for the intent policy alone, which has no Gaussian factor). Writes
    ``keys.candidate_pre_tanh`` and ``keys.candidate_actions`` (``[*batch, K, d]``, inside the bounds).

    Args:
        num_candidates (int): ``K >= 2``.
        task_temperature (float): ``T_φ > 0``.

    Keyword Args:
        action_spec (TensorSpec, optional): the env's bounded action spec. Defaults to ``[-1, 1]`` per entry.
        action_dim (int, optional): ``d``, needed without an action spec.
        proposal (str, optional): ``"task"`` (default) or ``"uniform"``.
        keys (ContinuousFusionKeys, optional): tensordict keys.
    """

    PROPOSALS = ("task", "uniform")

    def __init__(
        self,
        num_candidates: int,
        task_temperature: float,
        *,
        action_spec: TensorSpec | None = None,
        action_dim: int | None = None,
        proposal: str = "task",
        keys: ContinuousFusionKeys | None = None,
    ) -> None:
        super().__init__()
        if int(num_candidates) < 2:
            raise ValueError(
                f"num_candidates must be >= 2 (the task's mode and at least one draw), got {num_candidates}."
            )
        if proposal not in self.PROPOSALS:
            raise ValueError(f"proposal must be one of {self.PROPOSALS}, got {proposal!r}.")
        if action_spec is None and action_dim is None:
            raise ValueError("CandidateSampler needs the env's action_spec or action_dim.")
        dim = int(action_dim) if action_dim is not None else int(action_spec.shape[-1])
        low, high = action_bounds(action_spec, dim)
        self.register_buffer("action_low", low)
        self.register_buffer("action_high", high)
        self.num_candidates = int(num_candidates)
        self.task_temperature = check_positive_float(task_temperature, "task_temperature")
        self.proposal = proposal
        self.keys = keys = keys if keys is not None else ContinuousFusionKeys()
        self.in_keys = [keys.loc, keys.scale]
        self.out_keys = [keys.candidate_pre_tanh, keys.candidate_actions]

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        keys = self.keys
        loc, scale = tensordict.get(keys.loc), tensordict.get(keys.scale)
        _check_gaussian(loc, scale, f"task policy loc {keys.loc!r}", f"task policy scale {keys.scale!r}")
        draws = self.num_candidates - 1
        if self.proposal == "task":
            noise = torch.randn((*loc.shape[:-1], draws, loc.shape[-1]), dtype=loc.dtype, device=loc.device)
            drawn = loc.unsqueeze(-2) + math.sqrt(2.0 * self.task_temperature) * scale.unsqueeze(-2) * noise
        else:
            uniform = torch.rand((*loc.shape[:-1], draws, loc.shape[-1]), dtype=loc.dtype, device=loc.device)
            drawn = torch.atanh((2.0 * uniform - 1.0).clamp(-1 + 1e-6, 1 - 1e-6))
        pre_tanh = torch.cat([loc.unsqueeze(-2), drawn], dim=-2)
        tensordict.set(keys.candidate_pre_tanh, pre_tanh)
        tensordict.set(keys.candidate_actions, squash_action(pre_tanh, self.action_low, self.action_high))
        return tensordict

    def extra_repr(self) -> str:
        return f"num_candidates={self.num_candidates}, task_temperature={self.task_temperature}, proposal={self.proposal!r}"


class SampledPolicyFusion(TensorDictModuleBase):
    """Picks one of the candidate actions by the fused policy ``π_f ∝ N(u; μ, 2T_φσ²) · exp(Q'(s, a(u)) / (2T_ψ))``.

    Reads the candidates of :class:`CandidateSampler`, the intent values ``Q'(s, a_k)`` (``keys.intent_action_value``,
    ``[*batch, K]``, e.g. from :class:`~torchrl_fusion.modules.ContinuousIntentLSTM`), the task's ``loc``/``scale``,
    ``T_ψ`` and ``keys.last_intent_value``. With ``ExplorationType.RANDOM`` the action is resampled among the drawn
    candidates ``1..K−1`` with self-normalised weights ``exp(Q'/(2T_ψ))`` (the proposal's density cancels); otherwise
    it is the candidate of highest fused density, ``log N(u_k; μ, 2T_φσ²) + Q'/(2T_ψ)``, the task's mode included.
    With ``fusion="intent"`` (the intent policy alone, candidates from ``proposal="uniform"``) the Gaussian factor is
    left out, the weights are ``exp(Q'/T_ψ)`` and the task's mode is never chosen: the action is the best or a
    resampled one of the ``K − 1`` uniform draws.

    Writes ``keys.action``, ``keys.candidate_index``, over the candidates ``keys.task_log_prob`` (the tempered task
    Gaussian's log-density, pre-tanh), ``keys.intent_log_prob`` (``log_softmax(Q'/T_ψ)``), ``keys.fused_log_prob``
    (the distribution the action was picked from) and the candidate redistributed rewards
    ``keys.redistributed_reward`` ``= Q'_t(a_k) − Q'_{t−1}(a_{t−1})``, from which
    :class:`~torchrl_fusion.transforms.DynamicTemperature` takes ``r'`` of the candidate taken, relative to the
    candidates' mean (as it is relative to the mean over actions for discrete ones).

    Args:
        task_temperature (float): ``T_φ > 0`` (the same as the :class:`CandidateSampler`'s).

    Keyword Args:
        intent_temperature (float, optional): a fixed ``T_ψ``; ``None`` (default) reads it per row (dynamic).
        fusion (str, optional): ``"geometric"`` (Eq. 5, default) or ``"intent"``.
        keys (ContinuousFusionKeys, optional): tensordict keys.
        default_interaction_type (ExplorationType, optional): used when no exploration type is set. Defaults to
            ``ExplorationType.DETERMINISTIC``.
    """

    FUSIONS = ("geometric", "intent")

    def __init__(
        self,
        task_temperature: float,
        *,
        intent_temperature: float | None = None,
        fusion: str = "geometric",
        keys: ContinuousFusionKeys | None = None,
        default_interaction_type: ExplorationType = ExplorationType.DETERMINISTIC,
    ) -> None:
        super().__init__()
        if fusion not in self.FUSIONS:
            raise ValueError(f"SampledPolicyFusion's fusion must be one of {self.FUSIONS}, got {fusion!r}.")
        self.keys = keys = keys if keys is not None else ContinuousFusionKeys()
        self.task_temperature = check_positive_float(task_temperature, "task_temperature")
        self.intent_temperature = (
            None if intent_temperature is None else check_positive_float(intent_temperature, "intent_temperature")
        )
        self.fusion = fusion
        self.default_interaction_type = default_interaction_type
        self.in_keys = [
            keys.loc,
            keys.scale,
            keys.candidate_pre_tanh,
            keys.candidate_actions,
            keys.intent_action_value,
            keys.last_intent_value,
        ]
        if self.intent_temperature is None:
            self.in_keys.append(keys.intent_temperature)
        self.out_keys = [
            keys.action,
            keys.candidate_index,
            keys.task_log_prob,
            keys.intent_log_prob,
            keys.fused_log_prob,
            keys.redistributed_reward,
        ]

    @property
    def is_dynamic(self) -> bool:
        return self.intent_temperature is None

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        keys = self.keys
        loc, scale = tensordict.get(keys.loc), tensordict.get(keys.scale)
        pre_tanh = tensordict.get(keys.candidate_pre_tanh)
        q_intent = tensordict.get(keys.intent_action_value)
        if q_intent.shape != pre_tanh.shape[:-1]:
            raise ValueError(
                f"intent values {keys.intent_action_value!r} have shape {tuple(q_intent.shape)}; expected one per "
                f"candidate, {tuple(pre_tanh.shape[:-1])}."
            )
        check_finite_tensor(q_intent, f"intent values {keys.intent_action_value!r}")
        intent_temperature = self.intent_temperature
        if intent_temperature is None:
            intent_temperature = _dynamic_temperature(tensordict, keys)
        intent_temperature = _row_temperature(intent_temperature, q_intent, "intent temperature")

        intent_log_prob = torch.log_softmax(q_intent / intent_temperature, dim=-1)
        task_log_density = (
            torch.distributions.Normal(loc.unsqueeze(-2), math.sqrt(self.task_temperature) * scale.unsqueeze(-2))
            .log_prob(pre_tanh)
            .sum(-1)
        )
        if self.fusion == "geometric":
            proposal_log_density = (
                torch.distributions.Normal(
                    loc.unsqueeze(-2), math.sqrt(2.0 * self.task_temperature) * scale.unsqueeze(-2)
                )
                .log_prob(pre_tanh)
                .sum(-1)
            )
            weight = q_intent / (2.0 * intent_temperature)
        else:  # the intent policy alone: the task's mode (candidate 0) is not one of its candidates
            proposal_log_density = torch.zeros_like(q_intent)
            weight = (q_intent / intent_temperature).clone()
            weight[..., 0] = -math.inf

        interaction = exploration_type() or self.default_interaction_type
        if interaction == ExplorationType.RANDOM:
            # Self-normalised importance resampling among the drawn candidates; the mode (candidate 0) is not a draw.
            log_weights = weight.clone()
            log_weights[..., 0] = -math.inf
            fused_log_prob = torch.log_softmax(log_weights, dim=-1)
            flat = fused_log_prob.exp().reshape(-1, fused_log_prob.shape[-1])
            index = torch.multinomial(flat, 1).reshape(fused_log_prob.shape[:-1])
        else:
            fused_log_prob = torch.log_softmax(proposal_log_density + weight, dim=-1)
            index = fused_log_prob.argmax(-1)

        actions = tensordict.get(keys.candidate_actions)
        gather = index.reshape(*index.shape, 1, 1).expand(*index.shape, 1, actions.shape[-1])
        last_value = tensordict.get(keys.last_intent_value, None)
        tensordict.set(keys.action, actions.gather(-2, gather).squeeze(-2))
        tensordict.set(keys.candidate_index, index)
        tensordict.set(keys.task_log_prob, task_log_density)
        tensordict.set(keys.intent_log_prob, intent_log_prob)
        tensordict.set(keys.fused_log_prob, fused_log_prob)
        tensordict.set(keys.redistributed_reward, q_intent if last_value is None else q_intent - last_value)
        return tensordict

    def extra_repr(self) -> str:
        intent = "dynamic (from the tensordict)" if self.is_dynamic else self.intent_temperature
        return f"fusion={self.fusion!r}, task_temperature={self.task_temperature}, intent_temperature={intent}"
