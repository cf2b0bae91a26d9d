"""Feedback on stored trajectories: the simulated human, noise models, snippets and users' score files."""
from torchrl_fusion.feedback.simulated_human import FEEDBACK_TYPES, MODES, FeedbackNoise, SimulatedHuman, snippets

__all__ = ["FEEDBACK_TYPES", "MODES", "FeedbackNoise", "SimulatedHuman", "snippets"]
