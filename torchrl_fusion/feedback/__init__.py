"""Feedback on stored trajectories: wishes, the simulated human, noise models, snippets and users' score files."""

from torchrl_fusion.feedback.simulated_human import FEEDBACK_TYPES, FeedbackNoise, SimulatedHuman, snippets
from torchrl_fusion.feedback.wish import MODES, EpisodeScoreWish, SignalWish, Wish, WishTerm, as_wish

__all__ = [
    "FEEDBACK_TYPES",
    "MODES",
    "EpisodeScoreWish",
    "FeedbackNoise",
    "SignalWish",
    "SimulatedHuman",
    "Wish",
    "WishTerm",
    "as_wish",
    "snippets",
]
