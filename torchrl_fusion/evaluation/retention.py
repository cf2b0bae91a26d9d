"""Retention: the share of a reference policy's return another policy keeps (one formula for every consumer)."""

from __future__ import annotations

__all__ = ["retention"]


def retention(dynamic: float, dqn: float, floor: float | None = None) -> float | None:
    """The share of the DQN's return that another policy keeps, for returns of any sign.

    Without a floor: ``1 − (dqn − dynamic) / |dqn|`` — the return lost, relative to the DQN's — which equals
    ``dynamic / dqn`` when the DQN's return is positive and stays meaningful when it is negative (DQN −100,
    dynamic −150: 0.5, not 1.5). With a ``floor`` (stated in the wish's target as ``score_floor``):
    ``(dynamic − floor) / (dqn − floor)``, the share of the DQN's gain over the floor. The floor is the return of an
    episode that *fails* the task (a time-out without success: −500 on Acrobot, −100 on a 100-step CliffWalking),
    not the worst return possible: below that, a policy that never succeeds looks kept (:func:`pattern_check` prints
    the floor-free figure beside it).

    Returns ``None`` where it is undefined: a DQN return of 0 (no floor), or not above the floor.

    Examples:
        >>> retention(190.0, 200.0), retention(-150.0, -100.0), retention(-90.0, -100.0)
        (0.95, 0.5, 1.1)
        >>> retention(-100.0, -80.0, floor=-500.0)
        0.9523809523809523
    """
    if floor is not None:
        return (dynamic - floor) / (dqn - floor) if dqn > floor else None
    return 1.0 - (dqn - dynamic) / abs(dqn) if dqn else None
