"""Small environments and stand-in modules for tests, examples and user extensions."""

from torchrl_fusion.testing.credit_assignment import marker_episodes
from torchrl_fusion.testing.faults import die_once, raise_value_error
from torchrl_fusion.testing.line_world import LineWorldEnv, corridor_action_values
from torchrl_fusion.testing.modules import linear_q_module, tabular_q_module
from torchrl_fusion.testing.scales import QUICKSTART_TINY

__all__ = [
    "QUICKSTART_TINY",
    "LineWorldEnv",
    "corridor_action_values",
    "die_once",
    "linear_q_module",
    "marker_episodes",
    "raise_value_error",
    "tabular_q_module",
]
