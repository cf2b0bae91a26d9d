"""The labelling queue in active order: after every few scores, the episodes an ensemble of intent models disagrees
on most are moved to the front (``label.order=active``)."""

from __future__ import annotations

import threading
from collections.abc import Callable

from torchrl_fusion.labelling.labels import LabelStore

__all__ = ["ActiveOrder"]


class ActiveOrder:
    """Reorders a :class:`LabelStore`'s unscored episodes by ``rank`` each time ``every`` more episodes are scored.

    The scored episodes keep their places at the head of the queue; the others follow in ``rank``'s order. The
    ranking (an ensemble's training, seconds to a minute) runs in a background thread, so the page keeps serving the
    current order meanwhile; the new order is saved with the labels (``queue.json``): a restart resumes it.

    Args:
        store (LabelStore): the queue and its scores (graded or binary).
        rank (callable): ``rank(scores: {episode id: mean score}, unscored: [episode id]) -> [episode id]``, the
            unscored ids, the one to score next first.
        every (int): how many new scores (merged over annotators) trigger a new ranking.
        background (bool, optional): rank in a thread (the server); ``False`` ranks in the call (tests, scripts).
            Defaults to ``True``.
    """

    def __init__(self, store: LabelStore, rank: Callable, every: int, background: bool = True) -> None:
        if store.pairwise:
            raise ValueError("the active order ranks episodes to score, not pairs to compare.")
        if every < 1:
            raise ValueError(f"the active order ranks again every {every} scores: give at least 1.")
        self.store, self.rank, self.every, self.background = store, rank, every, background
        self.refits = 0
        self.error: str | None = None
        self._ranked_at = len(store.mean_scores())
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()

    @property
    def ranking(self) -> bool:
        """Whether a new order is being computed."""
        return self._thread is not None and self._thread.is_alive()

    def notify(self) -> None:
        """Called after each answer: ranks again once ``every`` more episodes hold a score than at the last ranking."""
        with self._lock:
            if self.ranking or len(self.store.mean_scores()) - self._ranked_at < self.every:
                return
            self._ranked_at = len(self.store.mean_scores())
            if not self.background:
                return self._reorder()
            self._thread = threading.Thread(target=self._reorder, name="active-order", daemon=True)
            self._thread.start()

    def wait(self, timeout: float | None = None) -> None:
        """Blocks until a ranking in progress has finished."""
        thread = self._thread
        if thread is not None:
            thread.join(timeout)

    def _reorder(self) -> None:
        scores = self.store.mean_scores()
        scored = [item for item in self.store.queue if item in scores]
        unscored = [item for item in self.store.queue if item not in scores]
        try:
            ranked = self.rank(scores, unscored)
        except Exception as err:  # noqa: BLE001 — the page says it, and the current order stays in use
            self.error = f"the active order could not be computed ({type(err).__name__}: {str(err)[:200]})"
            return
        # Episodes scored while the ranking ran stay where the head of the queue is.
        scores = self.store.mean_scores()
        late = [item for item in ranked if item in scores]
        self.store.reorder(scored + late + [item for item in ranked if item not in scores])
        self.refits += 1
        self.error = None

    def status(self) -> dict:
        """What the page shows: ``{"order": "active", "ranking", "refits", "every", "error"}``."""
        return {
            "order": "active",
            "ranking": self.ranking,
            "refits": self.refits,
            "every": self.every,
            "error": self.error,
        }
