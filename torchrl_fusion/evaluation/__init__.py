"""Evaluation outside the recipes: complete episodes of any policy on any env, a fixed quota per sub-environment."""

from torchrl_fusion.evaluation.episodes import collect_episodes, evaluate_policy, split_episodes

__all__ = ["collect_episodes", "evaluate_policy", "split_episodes"]
