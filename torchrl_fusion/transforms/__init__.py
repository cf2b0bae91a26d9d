"""Transforms: the fusion's state-carrying env transforms, and reward shaping of sampled batches."""

from torchrl_fusion.transforms.dynamic_temperature import DynamicTemperature
from torchrl_fusion.transforms.intent_window import IntentWindow
from torchrl_fusion.transforms.reward_shaping import RewardShaping
from torchrl_fusion.transforms.task_budget import TaskBudgetTracker

__all__ = ["DynamicTemperature", "IntentWindow", "RewardShaping", "TaskBudgetTracker"]
