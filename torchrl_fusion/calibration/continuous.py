"""Fusion temperatures for continuous actions from stored data alone: the rules of :func:`calibrate_fusion`, stated on
the candidate actions that :class:`~torchrl_fusion.modules.ContinuousFusedActor` weighs."""

from __future__ import annotations

import math

import torch
from tensordict import TensorDictBase, unravel_key
from tensordict.nn import TensorDictModuleBase

from torchrl_fusion.calibration.temperatures import (
    DEFAULT_RULES,
    FusionCalibration,
    _episode_scores,
    _quantiles,
    check_rules,
    schedule_rules,
)
from torchrl_fusion.modules.gaussian_fusion import ContinuousFusionKeys, squash_action

__all__ = ["calibrate_continuous_fusion", "squashed_entropy_per_dim", "stored_candidate_values"]


def squashed_entropy_per_dim(loc: torch.Tensor, scale: torch.Tensor, temperature: float, noise: torch.Tensor) -> float:
    """The mean entropy per action dimension, in nats, of ``tanh(u)``, ``u ~ N(loc, temperature · scale²)``, on
    ``[-1, 1]`` (Monte Carlo over ``noise`` ``[S, *loc.shape]``): ``E[−log N(u) + Σ log(1 − tanh²(u))] / d``."""
    spread = math.sqrt(temperature) * scale
    u = loc + spread * noise
    log_density = torch.distributions.Normal(loc, spread).log_prob(u) - torch.log1p(-torch.tanh(u).pow(2) + 1e-12)
    return float(-log_density.mean())


def _task_temperature_for_entropy(loc: torch.Tensor, scale: torch.Tensor, share: float, seed: int) -> float:
    """Rule 1 for a tanh-Gaussian: the smallest ``T_φ >= 1`` at which the tempered task policy's mean entropy per
    dimension lies ``share`` of the way from its own (``T_φ = 1``) to the uniform policy's, ``log 2``.

    A squashed Gaussian's entropy rises with ``T`` and falls again once the ``tanh`` piles the mass at the bounds, so
    the search walks up a grid of ``log T`` (steps of 0.25) to the first point past the target and bisects there; if
    the target lies above the entropy's peak, the peak's ``T`` is returned."""
    noise = torch.randn((64, *loc.shape), generator=torch.Generator().manual_seed(seed), dtype=loc.dtype)
    own = squashed_entropy_per_dim(loc, scale, 1.0, noise)
    target = own + share * (math.log(2.0) - own)
    grid = [0.25 * k for k in range(81)]  # log T in [0, 20]
    entropies = [squashed_entropy_per_dim(loc, scale, math.exp(x), noise) for x in grid]
    above = next((k for k, h in enumerate(entropies) if h >= target), None)
    if above is None:
        return math.exp(grid[max(range(len(grid)), key=entropies.__getitem__)])
    if above == 0:
        return 1.0
    low, high = grid[above - 1], grid[above]
    for _ in range(30):
        middle = 0.5 * (low + high)
        if squashed_entropy_per_dim(loc, scale, math.exp(middle), noise) < target:
            low = middle
        else:
            high = middle
    return math.exp(high)


@torch.no_grad()
def stored_candidate_values(
    episodes: TensorDictBase,
    task_module: TensorDictModuleBase,
    intent_module: TensorDictModuleBase,
    action_low: torch.Tensor,
    action_high: torch.Tensor,
    *,
    num_candidates: int = 32,
    task_temperature: float = 1.0,
    keys: ContinuousFusionKeys | None = None,
    mask_key: str = "mask",
    generator: torch.Generator | None = None,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """``Q'`` of the stored action and of the fused actor's candidates at every stored step, no environment step.

    The intent model runs in step mode along each stored episode, its state advanced by the stored action, as in
    training. At each step it scores ``num_candidates + 1`` actions: the stored one (index 0), then the candidates
    :class:`~torchrl_fusion.modules.CandidateSampler` would draw — the task's mode (index 1) and
    ``num_candidates − 1`` draws from ``N(μ, 2T_φσ²)``.

    Returns:
        ``(q_intent, log_proposal, valid)``: ``[K, T, num_candidates + 1]`` intent values, the candidates'
        log-density under ``N(μ, 2T_φσ²)`` (pre-tanh, ``nan`` at index 0: the stored action is not a draw) and
        the valid-step mask ``[K, T]``.
    """
    keys = keys if keys is not None else ContinuousFusionKeys()
    if episodes.ndim != 2:
        raise ValueError(f"episodes must be [K, T] padded episodes, got batch size {tuple(episodes.batch_size)}.")
    valid = episodes.get(mask_key, None)
    valid = torch.ones(episodes.batch_size, dtype=torch.bool) if valid is None else valid.reshape(episodes.batch_size)
    update = intent_module.update_module()
    state_key = update.out_keys[0][1:] if len(update.out_keys[0]) > 2 else update.out_keys[0][1]
    state = None
    values, log_proposals = [], []
    for t in range(episodes.shape[1]):
        step = episodes[:, t].exclude("next", mask_key).clone(False)
        step.set(intent_module.keys.is_init, torch.full((episodes.shape[0], 1), t == 0, dtype=torch.bool))
        if state is not None:
            step.set(state_key, state)
        task_module(step)
        loc, scale = step.get(keys.loc), step.get(keys.scale)
        spread = math.sqrt(2.0 * task_temperature) * scale.unsqueeze(-2)
        noise = torch.randn((*loc.shape[:-1], num_candidates - 1, loc.shape[-1]), generator=generator)
        pre_tanh = torch.cat([loc.unsqueeze(-2), loc.unsqueeze(-2) + spread * noise.to(loc.dtype)], -2)
        candidates = squash_action(pre_tanh, action_low, action_high)
        stored = step.get(keys.action).unsqueeze(-2).to(candidates.dtype)
        step.set(keys.candidate_actions, torch.cat([stored, candidates], -2))
        intent_module(step)
        step.set(keys.candidate_index, torch.zeros(episodes.shape[0], dtype=torch.long))
        update(step)
        state = step.get(unravel_key(("next", state_key)))
        values.append(step.get(keys.intent_action_value))
        log_proposal = torch.distributions.Normal(loc.unsqueeze(-2), spread).log_prob(pre_tanh).sum(-1)
        log_proposals.append(torch.cat([torch.full_like(log_proposal[..., :1], math.nan), log_proposal], -1))
    return torch.stack(values, 1).double(), torch.stack(log_proposals, 1).double(), valid.bool()


def calibrate_continuous_fusion(
    episodes: TensorDictBase,
    task_module: TensorDictModuleBase,
    intent_module: TensorDictModuleBase,
    action_low: torch.Tensor,
    action_high: torch.Tensor,
    *,
    score_key: str = "score",
    task_temperature: float | None = None,
    task_entropy: float = DEFAULT_RULES["task_entropy"],
    num_candidates: int = 32,
    intent_decides: float = DEFAULT_RULES["intent_decides"],
    task_decides: float = DEFAULT_RULES["task_decides"],
    slope_factor: float = DEFAULT_RULES["slope_factor"],
    eta_rule: str = DEFAULT_RULES["eta_rule"],
    keys: ContinuousFusionKeys | None = None,
    mask_key: str = "mask",
    seed: int = 0,
) -> FusionCalibration:
    """Chooses ``T_min``, ``T_max``, ``m`` and ``η`` of continuous dynamic fusion from stored, scored episodes.

    The rules of :func:`~torchrl_fusion.calibration.calibrate_fusion`, with the same constants (chosen on the discrete
    environments' tuning seeds, never on this one), stated on the candidates the fused actor weighs:

    1. ``T_φ``: the temperature at which the tempered task policy ``N(μ, T_φσ²)``, squashed, has a mean entropy per
       action dimension (over the stored states, on the action box scaled to ``[-1, 1]``) ``task_entropy`` (0.5) of
       the way from the trained policy's own (``T_φ = 1``) to the uniform policy's — the discrete rule's "half-way
       between greedy and uniform", with the trained policy in the place of greedy. Without it a trained SAC
       policy (nearly deterministic once its entropy coefficient has decayed) draws every candidate within a few
       hundredths of its mode, and no intent value can move the action. ``task_temperature`` sets ``T_φ`` instead.
    2. *Who decides*. The greedy fused action is the candidate of highest ``log q(u_k) + Q'_k / (2T_ψ)``, with
       ``q = N(μ, 2T_φσ²)``; a candidate ``k`` replaces the task's mode ``μ`` (candidate 1) exactly when
       ``1/(2T_ψ) > λ_k = (log q(μ) − log q(u_k)) / (Q'_k − Q'_μ)`` for ``Q'_k > Q'_μ``. With ``λ*`` the smallest
       ``λ_k`` of each stored state where some candidate beats the mode on ``Q'`` (a conflict state),
       ``T_min = 1 / (2 · quantile(λ*, intent_decides))`` (the intent moves the action off the task's mode in half
       of them) and ``T_max = 1 / (2 · quantile(λ*, 1 − task_decides))`` (the task keeps its mode in three quarters).
    3. ``m = slope_factor / median |r'|``, ``r' = Q'(a_t) − mean_k Q'(a_k)`` along the stored actions, the
       increments ``g`` adds up (:class:`~torchrl_fusion.transforms.DynamicTemperature`).
    4. ``η = 0`` (``eta_rule="zero"``) or the midpoint of the liked and disliked episodes' median final ``g``.

    The candidates are random: ``seed`` fixes them. Returns a :class:`~torchrl_fusion.calibration.FusionCalibration`
    whose ``measured`` holds the ``λ*`` and ``|r'|`` quantiles, the conflict fraction and ``g_auc``.
    """
    check_rules(task_entropy, intent_decides, task_decides, slope_factor, eta_rule)
    if score_key not in episodes.keys():
        raise KeyError(f"the episodes have no {score_key!r} entry: calibration needs scored episodes.")
    keys = keys if keys is not None else ContinuousFusionKeys()
    valid_steps = episodes.get(mask_key).reshape(episodes.batch_size).bool() if mask_key in episodes.keys() else None
    if task_temperature is None:
        with torch.no_grad():
            stored = task_module(episodes.select(*task_module.in_keys).clone(False))
        loc, scale = stored.get(keys.loc), stored.get(keys.scale)
        if valid_steps is not None:
            loc, scale = loc[valid_steps], scale[valid_steps]
        task_temperature = _task_temperature_for_entropy(loc.double(), scale.double(), task_entropy, seed)
    generator = torch.Generator().manual_seed(seed)
    q, log_q, valid = stored_candidate_values(
        episodes,
        task_module,
        intent_module,
        action_low,
        action_high,
        num_candidates=num_candidates,
        task_temperature=task_temperature,
        keys=keys,
        mask_key=mask_key,
        generator=generator,
    )
    if not bool(torch.isfinite(q[valid]).all()):
        raise ValueError("the intent values Q' hold NaN or Inf on stored states; calibration needs finite values.")
    candidates, log_candidates = q[..., 1:][valid], log_q[..., 1:][valid]  # [N, K]: the mode first
    gain = candidates[:, 1:] - candidates[:, :1]
    cost = log_candidates[:, :1] - log_candidates[:, 1:]
    lam = torch.where(gain > 0, cost / gain.clamp_min(1e-300), math.inf).amin(-1)
    conflict = torch.isfinite(lam)
    if not bool(conflict.any()):
        raise ValueError(
            "no candidate action ever has a higher intent value than the task's mode on the stored states: fusion "
            "would change nothing, and T_min / T_max cannot be calibrated."
        )
    lam = lam[conflict].clamp_min(1e-12)
    lam_hi, lam_lo = float(torch.quantile(lam, intent_decides)), float(torch.quantile(lam, 1.0 - task_decides))
    t_min, t_max = 1.0 / (2.0 * lam_hi), 1.0 / (2.0 * min(lam_lo, lam_hi))

    shifted = torch.where(valid, q[..., 0] - q[..., 1:].mean(-1), 0.0)
    slope, eta, schedule_measured = schedule_rules(
        shifted, valid, _episode_scores(episodes, score_key), slope_factor, eta_rule
    )
    measured = {
        "episodes": int(episodes.shape[0]),
        "steps": int(valid.sum()),
        "num_candidates": num_candidates,
        "conflict_fraction": float(conflict.double().mean()),
        "lambda_star": _quantiles(lam),
        "intent_spread": _quantiles(candidates.amax(-1) - candidates.amin(-1)),
        **schedule_measured,
    }
    rules = {
        "task_entropy": task_entropy,
        "intent_decides": intent_decides,
        "task_decides": task_decides,
        "slope_factor": slope_factor,
        "eta_rule": eta_rule,
    }
    return FusionCalibration(
        t_task=float(task_temperature),
        t_min=t_min,
        t_max=t_max,
        eta=eta,
        slope=slope,
        measured=measured,
        rules=rules,
    )
