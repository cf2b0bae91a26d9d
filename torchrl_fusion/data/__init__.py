"""Trajectory storage: whole episodes in TorchRL replay buffers, and their scores."""

from torchrl_fusion.data.integrity import StorageDamaged
from torchrl_fusion.data.resize import resize_trajectories
from torchrl_fusion.data.score_files import ScoreFileError, read_pair_file, read_score_file
from torchrl_fusion.data.trajectories import TrajectoryStorage

__all__ = [
    "ScoreFileError",
    "StorageDamaged",
    "TrajectoryStorage",
    "read_pair_file",
    "read_score_file",
    "resize_trajectories",
]
