"""FrozenLake with a wish among equally short routes: keep to the lake's right shore on the way to the goal.

Everything the recipes need is the registration function :func:`frozenlake` (named by ``env.registration._target_``
in ``configs/frozenlake.yaml``) and the episode-level wish :func:`shore_share`; nothing in torchrl_fusion knows this
environment.
"""

from frozenlake_wish.registration import RandomStart, frozenlake, shore_share

__all__ = ["RandomStart", "frozenlake", "shore_share"]
