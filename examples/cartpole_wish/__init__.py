"""A user's own environment and wish, outside torchrl_fusion: gymnasium's CartPole, and a user who wants the cart
kept on the right half of the track while it balances.

Everything the recipes need is the registration function :func:`cartpole` (named by ``env.registration._target_``
in ``configs/cartpole.yaml``); nothing in torchrl_fusion knows this environment.
"""

from cartpole_wish.registration import CartSide, cartpole

__all__ = ["CartSide", "cartpole"]
