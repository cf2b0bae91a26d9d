"""Transforms: the fusion's state-carrying env transform and reward shaping for sampled batches."""
from torchrl_fusion.transforms.dynamic_temperature import DynamicTemperature
from torchrl_fusion.transforms.potential_shaping import PotentialShaping

__all__ = ["DynamicTemperature", "PotentialShaping"]
