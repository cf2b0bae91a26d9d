"""A user's own environment and an action-derived wish, outside torchrl_fusion: gymnasium's Acrobot, and a user who
wants it swung up with as little torque as possible (the zero-torque action as often as it can).

Everything the recipes need is the registration function :func:`acrobot` (named by ``env.registration._target_``
in ``configs/acrobot.yaml``); nothing in torchrl_fusion knows this environment. Acrobot's returns are negative
(−1 per step until the tip swings above the bar), so retention is the return kept relative to the DQN's, not a ratio.
"""

from acrobot_wish.registration import TorqueUse, acrobot, idle_share

__all__ = ["TorqueUse", "acrobot", "idle_share"]
