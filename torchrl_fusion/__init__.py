"""torchrl_fusion: personalise a trained TorchRL policy to a user's intent without new environment interaction.

The method is Dynamic Policy Fusion (Palattuparambil, Karimpanal and Rana): a task Q-network and an
intent Q-network learned by RUDDER return decomposition from trajectory-level feedback are turned into
Boltzmann policies and fused; the intent policy's temperature follows the accumulated human-induced reward.
"""

__version__ = "0.1.0"
