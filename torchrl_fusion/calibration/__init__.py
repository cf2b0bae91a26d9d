"""Fusion settings from stored data alone (no environment step): :func:`calibrate_fusion`."""
from torchrl_fusion.calibration.temperatures import FusionCalibration, calibrate_fusion, stored_action_values

__all__ = ["FusionCalibration", "calibrate_fusion", "stored_action_values"]
