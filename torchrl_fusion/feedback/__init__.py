"""Feedback on stored trajectories: wishes, the simulated human, noise models, snippets, the pairs compared and active selection."""

from torchrl_fusion.feedback.active import ActiveSelection, most_uncertain
from torchrl_fusion.feedback.pairs import draw_pairs
from torchrl_fusion.feedback.simulated_human import FEEDBACK_TYPES, FeedbackNoise, SimulatedHuman, snippets
from torchrl_fusion.feedback.wish import MODES, EpisodeScoreWish, SignalWish, Wish, WishTerm, as_wish

__all__ = [
    "ActiveSelection",
    "FEEDBACK_TYPES",
    "MODES",
    "EpisodeScoreWish",
    "FeedbackNoise",
    "SignalWish",
    "SimulatedHuman",
    "Wish",
    "WishTerm",
    "as_wish",
    "draw_pairs",
    "most_uncertain",
    "snippets",
]
