"""CliffWalking with a wish the DQN does not satisfy: keep away from the cliff's edge."""

from cliffwalking_wish.registration import cliffwalking

__all__ = ["cliffwalking"]
