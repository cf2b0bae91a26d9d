"""The intent model for continuous actions: the action is an input of the RUDDER LSTM, ``Q'(s, a)`` for any ``a``."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase, unravel_key
from tensordict.nn import TensorDictModuleBase
from torch import nn
from torchrl.data import TensorSpec

from torchrl_fusion._checks import check_finite_tensor
from torchrl_fusion.modules.intent.intent_lstm import IntentLSTM
from torchrl_fusion.modules.intent.keys import IntentKeys

__all__ = ["ActionFiLM", "ContinuousIntentLSTM", "CandidateStateUpdate", "action_bounds"]


def action_bounds(action_spec: TensorSpec | None, action_dim: int) -> tuple[torch.Tensor, torch.Tensor]:
    """``(low, high)`` of a bounded continuous action spec, each ``[action_dim]``; ``(-1, 1)`` without a spec.

    Raises a ``ValueError`` naming the spec when it is not bounded, not of ``action_dim`` entries, or not a float.
    """
    if action_spec is None:
        return -torch.ones(action_dim), torch.ones(action_dim)
    space = getattr(action_spec, "space", None)
    low, high = getattr(space, "low", None), getattr(space, "high", None)
    if low is None or high is None or not action_spec.dtype.is_floating_point:
        raise ValueError(
            f"a continuous action needs a bounded float action spec (torchrl's Bounded), got {action_spec!r}."
        )
    low, high = low.reshape(-1, action_dim)[0].float(), high.reshape(-1, action_dim)[0].float()
    if not (torch.isfinite(low).all() and torch.isfinite(high).all() and (high > low).all()):
        raise ValueError(f"the action spec's bounds must be finite with high > low, got low={low}, high={high}.")
    return low, high


class ActionFiLM(nn.Module):
    """Feature-wise linear modulation of the state by a continuous action: ``x = γ(a) ⊙ s + β(a)``.

    ``γ`` and ``β`` are affine in the action rescaled to ``[-1, 1]`` (the continuous counterpart of
    :class:`~torchrl_fusion.modules.FiLM`, which is affine in the action's one-hot).

    Args:
        num_features (int): size ``F`` of the state features.
        action_dim (int): size ``d`` of the action.

    Examples:
        >>> film = ActionFiLM(num_features=6, action_dim=2)
        >>> film(torch.randn(4, 6), torch.rand(4, 2)).shape
        torch.Size([4, 6])
    """

    def __init__(self, num_features: int, action_dim: int) -> None:
        super().__init__()
        self.num_features = int(num_features)
        self.action_dim = int(action_dim)
        self.scale = nn.Linear(action_dim, num_features)
        self.shift = nn.Linear(action_dim, num_features)

    def forward(self, features: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """``features [*batch, F]`` and ``action [*batch, d]`` (or ``features [*batch, F]`` and candidate actions
        ``[*batch, K, d]``, giving ``[*batch, K, F]``)."""
        action = action.to(self.scale.weight.dtype)
        if action.ndim == features.ndim + 1:
            features = features.unsqueeze(-2)
        return self.scale(action) * features + self.shift(action)


class ContinuousIntentLSTM(IntentLSTM):
    """:class:`IntentLSTM` for continuous actions: ``Q'(s_t, a)`` for any action ``a``, not one head per action.

    The action conditions the state features by :class:`ActionFiLM` (on the action rescaled from the spec's bounds
    to ``[-1, 1]``); the RUDDER cell, the two heads, :class:`~torchrl_fusion.objectives.RUDDERLoss` and the
    sequence mode are those of :class:`IntentLSTM`, with ``keys.action`` a ``[B, T, d]`` float entry.

    **Step mode** scores a set of candidate actions instead of every action: it reads ``keys.candidate_actions``
    (``[*batch, K, d]``, e.g. written by :class:`~torchrl_fusion.modules.CandidateSampler`) and writes
    ``keys.action_value`` ``Q'(s_t, a_k)`` (``[*batch, K]``) and the candidate states; :meth:`update_module`
    advances the carried state with the candidate taken (``keys.candidate_index``). ``Q'(s_t, a_t)`` in step mode
    equals ``Q̃_t`` in sequence mode on the same trajectory.

    Args:
        num_features (int): size ``F`` of the state features.
        action_dim (int): size ``d`` of the action.

    Keyword Args:
        action_spec (TensorSpec, optional): the env's bounded action spec; its bounds rescale the action to
            ``[-1, 1]``. Defaults to actions already in ``[-1, 1]``.
        hidden_size, head_hidden, feature_extractor, keys, default_recurrent_mode: as :class:`IntentLSTM`.

    Examples:
        >>> from tensordict import TensorDict
        >>> from torchrl.modules import set_recurrent_mode
        >>> model = ContinuousIntentLSTM(num_features=4, action_dim=2)
        >>> episodes = TensorDict({"observation": torch.randn(3, 6, 4), "action": torch.rand(3, 6, 2) * 2 - 1}, [3, 6])
        >>> with set_recurrent_mode(True):
        ...     model(episodes)["intent_value"].shape
        torch.Size([3, 6, 1])
        >>> step = TensorDict({"observation": torch.randn(3, 4), "is_init": torch.ones(3, 1, dtype=torch.bool),
        ...                    "candidate_actions": torch.rand(3, 8, 2) * 2 - 1}, [3])
        >>> model(step)["intent_action_value"].shape
        torch.Size([3, 8])
    """

    def __init__(
        self,
        num_features: int,
        action_dim: int,
        *,
        action_spec: TensorSpec | None = None,
        hidden_size: int = 64,
        head_hidden: int = 32,
        feature_extractor: nn.Module | None = None,
        keys: IntentKeys | None = None,
        default_recurrent_mode: bool = False,
    ) -> None:
        super().__init__(
            num_features,
            action_dim,
            hidden_size=hidden_size,
            head_hidden=head_hidden,
            feature_extractor=feature_extractor,
            keys=keys,
            default_recurrent_mode=default_recurrent_mode,
        )
        self.action_dim = int(action_dim)
        low, high = action_bounds(action_spec, self.action_dim)
        self.register_buffer("action_low", low)
        self.register_buffer("action_high", high)
        self.in_keys = [*self.in_keys, self.keys.candidate_actions]

    def _make_film(self, num_features: int, num_actions: int) -> nn.Module:
        return ActionFiLM(num_features, num_actions)

    def scaled_action(self, action: torch.Tensor, name: str) -> torch.Tensor:
        """The action rescaled to ``[-1, 1]``, after checking it is a finite ``[..., d]`` float inside the bounds."""
        if not action.is_floating_point() or action.shape[-1:] != (self.action_dim,):
            raise ValueError(
                f"{name} of shape {tuple(action.shape)} and dtype {action.dtype} is not a continuous action of "
                f"{self.action_dim} entries (a float [..., {self.action_dim}] tensor)."
            )
        check_finite_tensor(action, name)
        low, high = self.action_low, self.action_high
        tolerance = 1e-4 * (high - low)
        if bool(((action < low - tolerance) | (action > high + tolerance)).any()):
            raise ValueError(
                f"{name} holds values outside the action bounds [{low.tolist()}, {high.tolist()}] "
                f"(min {action.min().item():.4g}, max {action.max().item():.4g})."
            )
        return 2.0 * (action - low) / (high - low) - 1.0

    def _condition_on_actions_taken(
        self, features: torch.Tensor, tensordict: TensorDictBase, mask: torch.Tensor | None
    ) -> torch.Tensor:
        action = tensordict.get(self.keys.action)
        if action.shape[:2] != tensordict.batch_size:
            raise ValueError(
                f"action {self.keys.action!r} of shape {tuple(action.shape)} does not start with the batch shape "
                f"{tuple(tensordict.batch_size)}."
            )
        if mask is not None:  # padding may hold anything: a zero action there, which no valid step reads
            action = torch.where(mask.unsqueeze(-1), action, (self.action_low + self.action_high) / 2)
        return self.film(features, self.scaled_action(action, repr(self.keys.action)))

    def _candidate_cell_inputs(self, features: torch.Tensor, tensordict: TensorDictBase) -> torch.Tensor:
        """The cell inputs of ``K`` candidates at ``O(F·H)`` per state and ``O(d·H)`` per candidate, not ``O(F·H)``.

        FiLM is affine in the action and the cell's input layer linear before its ``tanh``:
        ``W(γ(a) ⊙ s + β(a)) + b = M a + v`` with ``M = W diag(s) A_γ + W A_β`` and ``v = W(s ⊙ c_γ + c_β) + b``
        (``γ(a) = A_γ a + c_γ``, ``β(a) = A_β a + c_β``), computed once per state; the same values as the
        sequence mode's ``tanh(W · FiLM(s, a) + b)``, up to rounding."""
        candidates = self._scaled_candidates(tensordict)
        film, weight = self.film, self.cell.input_weight
        # diag(s) A_γ is [*batch, F, d]: W times it is one matrix product over the batch, no [*batch, H, F] tensor.
        matrix = torch.einsum("hf,...fd->...hd", weight, features.unsqueeze(-1) * film.scale.weight)
        matrix = matrix + weight @ film.shift.weight  # [*batch, H, d]
        offset = (features * film.scale.bias + film.shift.bias) @ weight.T + self.cell.input_bias  # [*batch, H]
        return torch.tanh(candidates @ matrix.transpose(-1, -2) + offset.unsqueeze(-2))

    def _condition_on_candidates(self, features: torch.Tensor, tensordict: TensorDictBase) -> torch.Tensor:
        return self.film(features, self._scaled_candidates(tensordict))

    def _scaled_candidates(self, tensordict: TensorDictBase) -> torch.Tensor:
        candidates = tensordict.get(self.keys.candidate_actions, None)
        if candidates is None:
            raise KeyError(
                f"ContinuousIntentLSTM's step mode scores the candidate actions {self.keys.candidate_actions!r}, which "
                f"are not in the tensordict; run a CandidateSampler before it (ContinuousFusedActor does)."
            )
        batch = tensordict.batch_size
        if candidates.ndim != len(batch) + 2 or candidates.shape[: len(batch)] != batch:
            raise ValueError(
                f"candidate actions {self.keys.candidate_actions!r} have shape {tuple(candidates.shape)}, expected "
                f"[*batch, K, {self.action_dim}] for batch size {tuple(batch)}."
            )
        return self.scaled_action(candidates, repr(self.keys.candidate_actions)).to(self.film.scale.weight.dtype)

    def update_module(self) -> CandidateStateUpdate:
        return CandidateStateUpdate(keys=self.keys)


class CandidateStateUpdate(TensorDictModuleBase):
    """Selects the candidate state of the candidate taken: ``("next", keys.state) = c_t(a_k)``, ``k`` from
    ``keys.candidate_index``; removes the transient candidate states."""

    def __init__(self, *, keys: IntentKeys | None = None) -> None:
        super().__init__()
        self.keys = keys = keys if keys is not None else IntentKeys()
        self.in_keys = [keys.state_candidates, keys.candidate_index]
        self.out_keys = [unravel_key(("next", keys.state))]

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        candidates = tensordict.pop(self.keys.state_candidates)
        index = tensordict.get(self.keys.candidate_index).long()
        if index.shape != candidates.shape[:-2] or (index < 0).any() or (index >= candidates.shape[-2]).any():
            raise ValueError(
                f"candidate index {self.keys.candidate_index!r} of shape {tuple(index.shape)} does not select one of "
                f"the {candidates.shape[-2]} candidates of each row (batch shape {tuple(candidates.shape[:-2])})."
            )
        gather_index = index.reshape(*index.shape, 1, 1).expand(*index.shape, 1, candidates.shape[-1])
        tensordict.set(self.out_keys[0], candidates.gather(-2, gather_index).squeeze(-2))
        return tensordict
