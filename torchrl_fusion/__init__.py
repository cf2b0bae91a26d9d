"""torchrl_fusion: personalise a trained TorchRL policy to a user's intent without new environment interaction.

The method is Dynamic Policy Fusion (Palattuparambil, Karimpanal and Rana): a task Q-network and an
intent Q-network learned by RUDDER return decomposition from trajectory-level feedback are turned into
Boltzmann policies and fused; the intent policy's temperature follows the accumulated human-induced reward.
"""

import os as _os
import sys as _sys

# Torch's OpenMP threads spin while they wait by default; on a machine other jobs share, spinning threads of several
# processes starve each other (measured on 2 cores beside two busy jobs: the quickstart's task stage took 359 s
# spinning, 100 s passive, 61 s with run.threads=1; 32 s either way when idle). Passive waiting changes no number,
# only how idle threads wait. It is read when torch loads OpenMP, so it applies only if torch is not imported yet;
# an OMP_WAIT_POLICY of the user's own is kept.
if "torch" not in _sys.modules:
    _os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

__version__ = "0.1.0"
