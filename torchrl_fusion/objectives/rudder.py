"""The RUDDER return-decomposition loss (paper appendix B)."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.utils import NestedKey
from torchrl.modules import set_recurrent_mode
from torchrl.objectives import LossModule

from torchrl_fusion._checks import check_finite_float

__all__ = ["RUDDERLoss"]


def _which_episode(tensordict, row: int) -> str:
    """``"episode 59 (batch row 3)"`` when the batch carries stored episode ids, else ``"batch row 3"``."""
    ids = tensordict.get("episode_id", None)
    return f"episode {int(ids[row].reshape(-1)[0])} (batch row {row})" if ids is not None else f"batch row {row}"


class RUDDERLoss(LossModule):
    """``L = w_m · L_m + w_c · L_c + w_e · L_e`` over the valid (unpadded) steps of each episode.

    With ``l`` the episode's score, ``Q̃_t`` the main head's prediction, ``β_t`` the look-ahead head's
    prediction of ``Q̃_{t+δ}`` and ``H`` the episode's last valid step:

    - ``L_m = (l − Q̃_H)²`` — the final prediction matches the score;
    - ``L_c = 1/(H+1) · Σ_{t≤H} (l − Q̃_t)²`` — every step predicts the score (continuous credit);
    - ``L_e = 1/(H−δ+1) · Σ_{t≤H−δ} (Q̃_{t+δ} − β_t)²`` — the auxiliary look-ahead task.

    Each term is averaged over the episodes of the batch (``L_e`` over the episodes longer than
    ``δ``; it is 0 when there are none). The output holds ``loss_main = w_m · L_m``,
    ``loss_continuous = w_c · L_c`` and ``loss_lookahead = w_e · L_e`` — the weights are applied
    inside each entry, so the entries sum to ``L`` — plus the detached diagnostics
    ``final_prediction_mae`` (``mean |l − Q̃_H|``) and ``score_mean``. The paper's weights are
    ``w_m = 1``, ``w_c = w_e = 0.1`` and ``δ = 3``.

    The loss runs its intent model in sequence mode on the input batch: a ``[B, T]`` tensordict of
    padded episodes with the model's inputs, the validity mask and the scores. For a causal model (``is_causal``, as
    :class:`~torchrl_fusion.modules.IntentLSTM`) the steps after the batch's longest episode are cut first (exact:
    no valid step's output depends on them), so the cost follows the batch's episodes, not the padding.

    To write another return-decomposition loss, copy this structure: an ``_AcceptedKeys`` dataclass,
    the model as a submodule, ``forward`` returning ``loss_*`` entries.

    Args:
        intent_model (IntentLSTM): writes ``value`` and ``lookahead`` in sequence mode.

    Keyword Args:
        delta (int, optional): the look-ahead ``δ >= 1``. Defaults to 3.
        main_weight (float, optional): ``w_m``. Defaults to 1.
        continuous_weight (float, optional): ``w_c``. Defaults to 0.1.
        lookahead_weight (float, optional): ``w_e``. Defaults to 0.1.

    Examples:
        >>> from tensordict import TensorDict
        >>> from torchrl_fusion.modules import IntentLSTM
        >>> loss = RUDDERLoss(IntentLSTM(num_features=5, num_actions=3))
        >>> batch = TensorDict({"observation": torch.randn(4, 9, 5), "action": torch.randint(3, (4, 9)),
        ...                     "mask": torch.ones(4, 9, dtype=torch.bool), "score": torch.randn(4, 1).expand(4, 9)}, [4, 9])
        >>> sorted(k for k in loss(batch).keys() if k.startswith("loss_"))
        ['loss_continuous', 'loss_lookahead', 'loss_main']
    """

    @dataclass
    class _AcceptedKeys:
        """Configurable tensordict keys (``loss.set_keys(score="my_label")``).

        Attributes:
            score: the episode's score ``l``, repeated at every step (``[B, T]`` or ``[B, T, 1]``), since a
                ``[B, T]`` tensordict holds per-step entries; it must be constant over each episode's valid steps.
            mask: ``[B, T]`` boolean validity of each step (all steps valid when absent).
            value: the main head's output ``Q̃``, ``[B, T, 1]``, written by the model.
            lookahead: the auxiliary head's output ``β``, ``[B, T, 1]``, written by the model.
        """

        score: NestedKey = "score"
        mask: NestedKey = "mask"
        value: NestedKey = "intent_value"
        lookahead: NestedKey = "intent_value_lookahead"

    default_keys = _AcceptedKeys
    tensor_keys: _AcceptedKeys
    out_keys = ["loss_main", "loss_continuous", "loss_lookahead", "final_prediction_mae", "score_mean"]

    def __init__(
        self,
        intent_model,
        *,
        delta: int = 3,
        main_weight: float = 1.0,
        continuous_weight: float = 0.1,
        lookahead_weight: float = 0.1,
    ) -> None:
        super().__init__()
        if int(delta) != delta or delta < 1:
            raise ValueError(f"delta must be an integer >= 1, got {delta!r}.")
        self.delta = int(delta)
        self.main_weight = check_finite_float(main_weight, "main_weight")
        self.continuous_weight = check_finite_float(continuous_weight, "continuous_weight")
        self.lookahead_weight = check_finite_float(lookahead_weight, "lookahead_weight")
        self.intent_model = intent_model
        model_keys = getattr(intent_model, "keys", None)
        if model_keys is not None:  # read what the model writes
            self.set_keys(value=model_keys.value, lookahead=model_keys.lookahead, mask=model_keys.mask)

    def _forward_value_estimator_keys(self, **kwargs) -> None:
        pass

    @property
    def in_keys(self):
        model_in = getattr(self.intent_model, "keys", None)
        extra = [model_in.observation, model_in.action] if model_in is not None else []
        return [*extra, self.tensor_keys.mask, self.tensor_keys.score]

    def _predictions(
        self, tensordict: TensorDictBase
    ) -> tuple[TensorDictBase, torch.Tensor, torch.Tensor, torch.Tensor]:
        """The model run in sequence mode on ``[B, T]`` episodes: ``(output, value [B, T], lookahead [B, T],
        mask [B, T])`` — for a causal model, the steps after the batch's longest episode cut first."""
        keys = self.tensor_keys
        given_mask = tensordict.get(keys.mask, None)
        causal = getattr(self.intent_model, "is_causal", False)
        if (
            causal
            and given_mask is not None
            and given_mask.dtype == torch.bool
            and given_mask.shape[:2] == tensordict.shape
        ):
            # Steps past every episode's end are padding: the model is causal, so cutting them changes no valid
            # step's output, and a batch of short episodes no longer pays for the longest stored one.
            valid_steps = given_mask.reshape(tensordict.shape).any(0)
            longest = int(valid_steps.nonzero().max()) + 1 if valid_steps.any() else tensordict.shape[1]
            if longest < tensordict.shape[1]:
                tensordict = tensordict[:, :longest]
        with set_recurrent_mode(True):
            tensordict = self.intent_model(tensordict.copy())
        value = tensordict.get(keys.value).squeeze(-1)  # [B, T]
        lookahead = tensordict.get(keys.lookahead).squeeze(-1)
        mask = tensordict.get(keys.mask, None)
        mask = torch.ones_like(value, dtype=torch.bool) if mask is None else mask.reshape(value.shape)
        return tensordict, value, lookahead, mask

    def _credit_terms(
        self, target: torch.Tensor, value: torch.Tensor, lookahead: torch.Tensor, valid: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """``(L_c, L_e)``, unweighted: every valid step's prediction against the episode's ``target`` ``[B]``, and
        the look-ahead head against the prediction ``δ`` steps later."""
        lengths = valid.sum(-1)
        loss_continuous = (((target.unsqueeze(-1) - value).square() * valid).sum(-1) / lengths).mean()
        delta = self.delta
        if value.shape[-1] > delta:
            target_valid = valid[:, delta:]  # step t + δ is valid, hence t too
            count = target_valid.sum(-1)
            per_episode = ((value[:, delta:] - lookahead[:, :-delta]).square() * target_valid).sum(-1)
            eligible = count > 0
            loss_lookahead = (per_episode[eligible] / count[eligible]).mean() if eligible.any() else value.sum() * 0
        else:
            loss_lookahead = value.sum() * 0
        return loss_continuous, loss_lookahead

    @torch.no_grad()
    def predicted_returns(self, tensordict: TensorDictBase) -> torch.Tensor:
        """Each of the ``[B, T]`` episodes' predicted return ``Q̃_H`` ``[B]``: the model's prediction at its last valid
        step (what :meth:`forward` fits to the score), without gradients. Active selection compares an ensemble's."""
        _, value, _, mask = self._predictions(tensordict)
        return self._final(value, mask.to(value.dtype))

    @staticmethod
    def _final(value: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
        """Each episode's prediction at its last valid step, ``Q̃_H`` ``[B]``."""
        return value.gather(-1, (valid.sum(-1).long() - 1).clamp_min(0).unsqueeze(-1)).squeeze(-1)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        keys = self.tensor_keys
        if tensordict.ndim != 2:
            raise ValueError(
                f"RUDDERLoss expects a [B, T] tensordict of episodes, got batch size {tuple(tensordict.batch_size)}."
            )
        if tensordict.batch_size.numel() == 0:
            raise ValueError(f"RUDDERLoss got an empty batch (batch size {tuple(tensordict.batch_size)}).")
        tensordict, value, lookahead, mask = self._predictions(tensordict)
        score = tensordict.get(keys.score).reshape(value.shape).to(value.dtype)
        if not bool(torch.isfinite(score[mask]).all()):
            row = int((~torch.isfinite(score) & mask).any(-1).nonzero()[0])
            raise ValueError(
                f"score {keys.score!r} is not finite in {_which_episode(tensordict, row)}; scores must be finite numbers."
            )
        if ((score != score[:, :1]) & mask).any():
            row = int(((score != score[:, :1]) & mask).any(-1).nonzero()[0])
            raise ValueError(
                f"score {keys.score!r} changes within {_which_episode(tensordict, row)}; give one score per "
                f"episode, repeated at every step."
            )
        score = score[:, 0]
        valid = mask.to(value.dtype)
        final = self._final(value, valid)
        loss_main = (score - final).square().mean()
        loss_continuous, loss_lookahead = self._credit_terms(score, value, lookahead, valid)
        return TensorDict(
            {
                "loss_main": self.main_weight * loss_main,
                "loss_continuous": self.continuous_weight * loss_continuous,
                "loss_lookahead": self.lookahead_weight * loss_lookahead,
                "final_prediction_mae": (score - final).abs().mean().detach(),
                "score_mean": score.mean().detach(),
            },
            batch_size=[],
        )
