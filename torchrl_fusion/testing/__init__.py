"""Small environments and stand-in modules for tests, examples and user extensions."""
from torchrl_fusion.testing.line_world import LineWorldEnv

__all__ = ["LineWorldEnv"]
