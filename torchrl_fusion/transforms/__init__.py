"""Environment transforms."""
from torchrl_fusion.transforms.dynamic_temperature import DynamicTemperature

__all__ = ["DynamicTemperature"]
