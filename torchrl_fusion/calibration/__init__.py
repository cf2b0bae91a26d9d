"""Fusion settings from stored data alone (no environment step): :func:`calibrate_fusion`."""

from torchrl_fusion.calibration.temperatures import (
    DEFAULT_RULES,
    RULES_CHOSEN_ON,
    FusionCalibration,
    calibrate_fusion,
    stored_action_values,
)

__all__ = ["DEFAULT_RULES", "RULES_CHOSEN_ON", "FusionCalibration", "calibrate_fusion", "stored_action_values"]
