"""Evaluation outside the recipes: complete episodes of any policy on any env, a fixed quota per sub-environment, and the retention
formula every verdict uses, and the statistics every table reports (95 % intervals, rank correlations)."""

from torchrl_fusion.evaluation.episodes import collect_episodes, evaluate_policy, split_episodes
from torchrl_fusion.evaluation.retention import retention
from torchrl_fusion.evaluation.statistics import bootstrap_mean_interval, interval, rank_correlation

__all__ = [
    "bootstrap_mean_interval",
    "collect_episodes",
    "evaluate_policy",
    "interval",
    "rank_correlation",
    "retention",
    "split_episodes",
]
