"""Trajectory storage: whole episodes in TorchRL replay buffers, and their scores."""

from torchrl_fusion.data.score_files import ScoreFileError
from torchrl_fusion.data.trajectories import StorageDamaged, TrajectoryStorage, read_score_file, resize_trajectories

__all__ = ["ScoreFileError", "StorageDamaged", "TrajectoryStorage", "read_score_file", "resize_trajectories"]
