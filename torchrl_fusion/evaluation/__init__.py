"""Evaluation outside the recipes: complete episodes of any policy on any env, a fixed quota per sub-environment, and the retention
formula every verdict uses."""

from torchrl_fusion.evaluation.episodes import collect_episodes, evaluate_policy, split_episodes
from torchrl_fusion.evaluation.retention import retention

__all__ = ["collect_episodes", "evaluate_policy", "retention", "split_episodes"]
