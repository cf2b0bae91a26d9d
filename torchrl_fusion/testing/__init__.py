"""Small environments and stand-in modules for tests, examples and user extensions."""

from torchrl_fusion.testing.credit_assignment import marker_episodes
from torchrl_fusion.testing.line_world import LineWorldEnv, corridor_action_values
from torchrl_fusion.testing.modules import linear_q_module, tabular_q_module

__all__ = ["LineWorldEnv", "corridor_action_values", "linear_q_module", "marker_episodes", "tabular_q_module"]
