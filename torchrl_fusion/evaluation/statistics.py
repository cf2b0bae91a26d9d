"""The statistics every table, verdict and prediction reports: one implementation of each.

- :func:`interval`: the mean and its 95 % Student-t interval over seeds (``scipy.stats.t``), what every results table,
  verdict and tuning grid prints;
- :func:`bootstrap_mean_interval`: the mean over stored episodes and a 95 % bootstrap interval (the predicted front);
- :func:`rank_correlation`: Spearman's ρ between predicted and measured outcomes (``scipy.stats.spearmanr``).
"""

from __future__ import annotations

import math
import warnings

import torch
from scipy import stats

__all__ = ["bootstrap_mean_interval", "interval", "rank_correlation"]


def interval(values, confidence: float = 0.95) -> tuple[float, float, float]:
    """The mean and its Student-t interval over independent values (seeds).

    Args:
        values (sequence of float): one value per seed.
        confidence (float, optional): the interval's coverage. Defaults to 0.95.

    Returns:
        ``(mean, low, high)``; the bounds are ``nan`` for fewer than two values (and the mean too for none).

    Examples:
        >>> mean, low, high = interval([1.0, 2.0, 3.0])
        >>> mean, round(low, 3), round(high, 3)
        (2.0, -0.484, 4.484)
    """
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must lie in (0, 1), got {confidence}.")
    values = [float(v) for v in values]
    n = len(values)
    mean = sum(values) / n if n else float("nan")
    if n < 2:
        return mean, float("nan"), float("nan")
    sd = (sum((v - mean) ** 2 for v in values) / (n - 1)) ** 0.5
    half = float(stats.t.ppf(0.5 + confidence / 2, n - 1)) * sd / math.sqrt(n)
    return mean, mean - half, mean + half


def bootstrap_mean_interval(
    per_episode: torch.Tensor, draws: int = 1000, seed: int = 0
) -> tuple[float, tuple[float, float]]:
    """The mean over stored episodes and a 95 % bootstrap interval of it (the episodes resampled ``draws`` times).

    Examples:
        >>> mean, (low, high) = bootstrap_mean_interval(torch.tensor([0.0, 1.0, 2.0, 3.0]))
        >>> mean, low <= mean <= high
        (1.5, True)
    """
    generator = torch.Generator().manual_seed(seed)
    rows = torch.randint(per_episode.numel(), (draws, per_episode.numel()), generator=generator)
    means = per_episode.double()[rows].mean(-1)
    low, high = torch.quantile(means, torch.tensor([0.025, 0.975], dtype=torch.float64))
    return float(per_episode.double().mean()), (float(low), float(high))


def rank_correlation(a, b) -> float:
    """Spearman's ρ (ties share their mean rank); ``nan`` when either side is constant or there are fewer than two
    pairs.

    Examples:
        >>> rank_correlation([1.0, 2.0, 3.0], [10.0, 30.0, 20.0])
        0.5
    """
    if len(a) != len(b):
        raise ValueError(f"rank_correlation needs pairs, got {len(a)} and {len(b)} values.")
    if len(a) < 2:
        return float("nan")
    with warnings.catch_warnings():  # a constant side: scipy warns and returns nan, which is the answer
        warnings.simplefilter("ignore", stats.ConstantInputWarning)
        return float(stats.spearmanr(a, b).statistic)
