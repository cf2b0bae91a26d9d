"""Active selection: which stored episodes the user scores next — those a small ensemble of intent models disagrees
on most."""

from __future__ import annotations

from dataclasses import dataclass

import torch

__all__ = ["ActiveSelection", "most_uncertain"]


@dataclass(frozen=True)
class ActiveSelection:
    """How the episodes to score are chosen in rounds (``intent.active``).

    The first round's share of the budget is drawn at random; before each later round, ``ensemble`` intent models are
    trained for ``updates`` updates each on the episodes scored so far (each on its own bootstrap resample, from its
    own initialisation), and the round takes the unscored episodes whose predicted returns they disagree on most
    (:func:`most_uncertain`). The final intent model then trains on every scored episode, as with random selection.
    The defaults were set before any measurement and not tuned.

    Args:
        rounds (int, optional): how many rounds the budget is split into (at least 2). Defaults to 5.
        ensemble (int, optional): intent models compared (at least 2). Defaults to 3.
        updates (int, optional): updates of each model per round. Defaults to 300.

    Examples:
        >>> ActiveSelection(rounds=4).per_round(150)
        38
    """

    rounds: int = 5
    ensemble: int = 3
    updates: int = 300

    def __post_init__(self):
        for name, least in (("rounds", 2), ("ensemble", 2), ("updates", 1)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < least:
                raise ValueError(f"ActiveSelection.{name} must be an integer of at least {least}, got {value!r}.")

    def per_round(self, budget: int) -> int:
        """How many episodes each round scores (the last round may score fewer)."""
        return -(-budget // self.rounds)


def most_uncertain(predictions: torch.Tensor, count: int) -> torch.Tensor:
    """The ``count`` candidates whose predictions spread most across the ensemble's members.

    Args:
        predictions (torch.Tensor): ``[M, K]``, member ``m``'s predicted return of candidate ``k`` (``M ≥ 2``).
        count (int): how many to pick (at most ``K``).

    Returns:
        the picked candidates' indices ``[count]``, most uncertain first (the standard deviation across members;
        ties broken by the lower index).

    Examples:
        >>> most_uncertain(torch.tensor([[0.0, 1.0, 0.5], [0.0, -1.0, 0.4]]), 2)
        tensor([1, 2])
    """
    if predictions.ndim != 2 or predictions.shape[0] < 2:
        raise ValueError(f"predictions must be [members >= 2, candidates], got shape {tuple(predictions.shape)}.")
    if not bool(torch.isfinite(predictions).all()):
        raise ValueError("an ensemble member predicted a non-finite return: its intent model diverged.")
    if not 0 <= count <= predictions.shape[1]:
        raise ValueError(f"cannot pick {count} of {predictions.shape[1]} candidates.")
    spread = predictions.std(0, unbiased=False)
    order = torch.sort(-spread, stable=True).indices  # stable: equal spreads keep the candidates' order
    return order[:count]
