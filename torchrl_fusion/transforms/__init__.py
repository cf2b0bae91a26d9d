"""Transforms: the fusion's state-carrying env transform, and reward shaping of sampled batches."""

from torchrl_fusion.transforms.dynamic_temperature import DynamicTemperature
from torchrl_fusion.transforms.reward_shaping import RewardShaping

__all__ = ["DynamicTemperature", "RewardShaping"]
