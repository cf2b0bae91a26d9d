"""Return decomposition from pairwise feedback: which of two episodes is closer to the wish (a Bradley-Terry loss)."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.utils import NestedKey

from torchrl_fusion._checks import check_finite_float
from torchrl_fusion.objectives.rudder import RUDDERLoss

__all__ = ["BradleyTerryLoss"]


class BradleyTerryLoss(RUDDERLoss):
    """RUDDER's return decomposition learned from pairs: ``L = w_m · L_BT + w_c · L_c + w_e · L_e + w_a · L_a``.

    Each pair ``(A, B)`` of episodes comes with ``y``, the probability that the user prefers ``A`` (1, 0, or 0.5 for
    "equal"). The model's predicted returns are its final predictions ``Q̃_H``; Bradley-Terry's model of the choice
    is ``P(A ≻ B) = σ(Q̃_H(A) − Q̃_H(B))``, and

    - ``L_BT = −[y · log σ(Δ) + (1 − y) · log σ(−Δ)]``, ``Δ = Q̃_H(A) − Q̃_H(B)``, averaged over the pairs;
    - ``L_c`` and ``L_e`` are :class:`RUDDERLoss`'s continuous and look-ahead terms, with each episode's own final
      prediction (detached) in place of the score it does not have: every step predicts where the episode ends up;
    - ``L_a = mean(Q̃_H²)`` anchors the predicted returns at 0 (Bradley-Terry sees only their differences).

    The output holds each weighted term (``loss_main`` is ``w_m · L_BT``; the entries sum to ``L``) and the detached
    diagnostics ``pair_accuracy`` (the share of the strict pairs whose preferred episode gets the larger predicted
    return) and ``preference_mean``.

    Args:
        intent_model (IntentLSTM): writes ``value`` and ``lookahead`` in sequence mode.

    Keyword Args:
        delta, main_weight, continuous_weight, lookahead_weight: as :class:`RUDDERLoss`'s.
        anchor_weight (float, optional): ``w_a``. Defaults to 0.01.

    Examples:
        >>> from torchrl_fusion.modules import IntentLSTM
        >>> loss = BradleyTerryLoss(IntentLSTM(num_features=5, num_actions=3))
        >>> preference = torch.tensor([1.0, 0.5, 0.0, 1.0])  # A preferred, equal, B preferred, A preferred
        >>> pairs = TensorDict({"observation": torch.randn(4, 2, 9, 5), "action": torch.randint(3, (4, 2, 9)),
        ...                     "mask": torch.ones(4, 2, 9, dtype=torch.bool),
        ...                     "preference": torch.stack([preference, 1 - preference], -1)[..., None].expand(4, 2, 9)},
        ...                    [4, 2, 9])
        >>> sorted(k for k in loss(pairs).keys() if k.startswith("loss_"))
        ['loss_anchor', 'loss_continuous', 'loss_lookahead', 'loss_main']
    """

    @dataclass
    class _AcceptedKeys(RUDDERLoss._AcceptedKeys):
        """Configurable tensordict keys (``loss.set_keys(preference="my_label")``).

        Attributes:
            preference: ``[B, 2, T]`` (or ``[B, 2, T, 1]``): the probability that this episode is the preferred one
                of its pair, repeated over its steps — ``y`` for the first episode, ``1 − y`` for the second.
            mask, value, lookahead: as :class:`RUDDERLoss`'s (``score`` is not read).
        """

        preference: NestedKey = "preference"

    default_keys = _AcceptedKeys
    tensor_keys: _AcceptedKeys
    out_keys = ["loss_main", "loss_continuous", "loss_lookahead", "loss_anchor", "pair_accuracy", "preference_mean"]

    def __init__(
        self,
        intent_model,
        *,
        delta: int = 3,
        main_weight: float = 1.0,
        continuous_weight: float = 0.1,
        lookahead_weight: float = 0.1,
        anchor_weight: float = 0.01,
    ) -> None:
        super().__init__(
            intent_model,
            delta=delta,
            main_weight=main_weight,
            continuous_weight=continuous_weight,
            lookahead_weight=lookahead_weight,
        )
        self.anchor_weight = check_finite_float(anchor_weight, "anchor_weight")

    @property
    def in_keys(self):
        return [k for k in super().in_keys if k != self.tensor_keys.score] + [self.tensor_keys.preference]

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        keys = self.tensor_keys
        if tensordict.ndim != 3 or tensordict.shape[1] != 2:
            raise ValueError(
                f"BradleyTerryLoss expects a [B, 2, T] tensordict of episode pairs, got batch size "
                f"{tuple(tensordict.batch_size)}."
            )
        pairs, horizon = tensordict.shape[0], tensordict.shape[2]
        if pairs == 0:
            raise ValueError("BradleyTerryLoss got an empty batch (no pairs).")
        preference = tensordict.get(keys.preference).reshape(pairs, 2, horizon).float()[..., 0]
        if not bool(torch.isfinite(preference).all()) or bool(((preference < 0) | (preference > 1)).any()):
            raise ValueError(f"{keys.preference!r} must be a probability in [0, 1] for every pair.")
        if not torch.allclose(preference.sum(-1), torch.ones(pairs)):
            raise ValueError(
                f"{keys.preference!r} of a pair's two episodes must add up to 1 (y for the first, 1 - y for the "
                f"second)."
            )
        flat = tensordict.reshape(pairs * 2, horizon)
        _, value, lookahead, mask = self._predictions(flat)
        valid = mask.to(value.dtype)
        final = self._final(value, valid)
        difference = final[0::2] - final[1::2]  # A − B for every pair
        y = preference[:, 0]
        loss_main = torch.nn.functional.binary_cross_entropy_with_logits(difference, y)
        loss_continuous, loss_lookahead = self._credit_terms(final.detach(), value, lookahead, valid)
        strict = y != 0.5
        agree = ((difference > 0) == (y > 0.5))[strict].float()
        return TensorDict(
            {
                "loss_main": self.main_weight * loss_main,
                "loss_continuous": self.continuous_weight * loss_continuous,
                "loss_lookahead": self.lookahead_weight * loss_lookahead,
                "loss_anchor": self.anchor_weight * final.square().mean(),
                "pair_accuracy": agree.mean().detach() if agree.numel() else torch.tensor(float("nan")),
                "preference_mean": y.mean().detach(),
            },
            batch_size=[],
        )
