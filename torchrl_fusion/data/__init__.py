"""Trajectory storage: whole episodes in TorchRL replay buffers, and their scores."""

from torchrl_fusion.data.trajectories import TrajectoryStorage, read_score_file, resize_trajectories

__all__ = ["TrajectoryStorage", "read_score_file", "resize_trajectories"]
