"""Fusion settings from stored data alone (no environment step): :func:`calibrate_fusion`, and what a setting will
cost and gain, predicted along the stored episodes: :func:`predict_greedy_fusion`."""

from torchrl_fusion.calibration.prediction import FusionPrediction, predict_greedy_fusion
from torchrl_fusion.calibration.temperatures import (
    DEFAULT_RULES,
    RULES_CHOSEN_ON,
    FusionCalibration,
    calibrate_fusion,
    stored_action_values,
)

__all__ = [
    "DEFAULT_RULES",
    "RULES_CHOSEN_ON",
    "FusionCalibration",
    "FusionPrediction",
    "calibrate_fusion",
    "predict_greedy_fusion",
    "stored_action_values",
]
