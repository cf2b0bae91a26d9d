"""The task-advantage budget a run's fused methods act under: when ``fusion.budget: auto`` asks for one, and the floor
it is a share above (:class:`~torchrl_fusion.modules.TaskAdvantageBudget`)."""

from __future__ import annotations

from torchrl_fusion.pipeline.config import ConfigError
from torchrl_fusion.pipeline.run import RunDirectory
from torchrl_fusion.pipeline.wishes import wish_targets

__all__ = ["DENSE_REWARDS", "budget_floor_of", "guarded_by_budget", "reward_density"]


DENSE_REWARDS = 0.5
"""``fusion.budget: auto`` guards a run only where at least this share of the stored steps carries a task reward."""


def reward_density(episodes) -> float:
    """The share of the stored (valid) steps of ``episodes`` whose task reward is not zero."""
    reward = episodes.get(("next", "reward")).reshape(*episodes.shape)
    mask = episodes.get("mask")
    return float((reward[mask] != 0).float().mean()) if mask.any() else 0.0


def guarded_by_budget(config: dict, within_budget: bool, density: float) -> bool:
    """Whether the fusion runs under a task-advantage budget after a predicted selection whose unguarded choice was
    ``within_budget``, on stored episodes whose steps carry a task reward at ``density``
    (:func:`reward_density`): always for a number in ``fusion.budget``; for ``auto`` (the default) exactly when no
    candidate was predicted to keep ``fusion.calibration.retention_budget`` *and* the task rewards most steps
    (:data:`DENSE_REWARDS`) — the budget then keeps the retention the prediction cannot vouch for, at
    ``retention_budget``, and the most wish-following candidate is chosen
    (:func:`~torchrl_fusion.calibration.choose_by_prediction` with ``guarded=True``). The budget bounds the task's
    *discounted* value; where the reward comes at the end alone (the grid's target, Pong's points) that value counts
    the time a success takes, which the score does not, and the budget would refuse detours that cost no score."""
    budget = config["fusion"].get("budget")
    if budget is None:
        return False
    return budget != "auto" or (not within_budget and density >= DENSE_REWARDS)


def budget_floor_of(config: dict) -> tuple[float, str]:
    """``fusion.budget_floor`` resolved, and its source: a number given wins (``"explicit"``); without a
    ``score_floor`` in the wish's target a failed episode is worth nothing (0, ``"no score floor"``); with one — the
    return of an episode that fails the task, a time-out without success — its discounted value when the floor's
    return is spread evenly over the longest stored episode's ``L`` steps, ``floor / L · (1 − γ^L) / (1 − γ)``
    (``"stored episodes"``): exact for a task that pays the same every step until it times out (CliffWalking's −1 a
    step for 100 steps: −63.4 at γ = 0.99, where the undiscounted −100 would raise its budget by 70 %).

    Raises:
        ConfigError: a score floor, but no stored episode (or no storage) to read ``L`` from.
    """
    given = config["fusion"].get("budget_floor")
    if given is not None:
        return float(given), "explicit"
    score_floor = (wish_targets(config, default=False) or {}).get("score_floor")
    if score_floor is None:
        return 0.0, "no score floor"
    run = RunDirectory(config)
    hint = "give fusion.budget_floor (a failed episode's value in the units of the task's Q) explicitly"
    if not (run.trajectories / "trajectories.json").exists():
        raise ConfigError(
            f"fusion.budget needs the stored trajectories (looked in {run.trajectories}) to value the score floor "
            f"{score_floor:g}; {hint}."
        )
    lengths = run.open_trajectories().episode_lengths
    if not lengths.numel():
        raise ConfigError(f"fusion.budget: the trajectory storage {run.trajectories} holds no episode; {hint}.")
    steps, gamma = int(lengths.max()), float(config["task"]["gamma"])
    discounted_steps = steps if gamma == 1.0 else (1.0 - gamma**steps) / (1.0 - gamma)
    return float(score_floor) / steps * discounted_steps, "stored episodes"
