"""Loss modules and optimisation settings."""

from torchrl_fusion.objectives.fitted_q import FittedQEvaluationLoss
from torchrl_fusion.objectives.optim import (
    RUDDER_AUTHORS_CODE,
    RUDDER_PAPER,
    VAE_PAPER,
    HeldOut,
    OptimConfig,
    held_out_loss,
    make_optimizer,
    optimisation_step,
)
from torchrl_fusion.objectives.preference import BradleyTerryLoss
from torchrl_fusion.objectives.rudder import RUDDERLoss
from torchrl_fusion.objectives.vae import VAELoss

__all__ = [
    "RUDDER_AUTHORS_CODE",
    "RUDDER_PAPER",
    "VAE_PAPER",
    "BradleyTerryLoss",
    "FittedQEvaluationLoss",
    "HeldOut",
    "OptimConfig",
    "RUDDERLoss",
    "VAELoss",
    "held_out_loss",
    "make_optimizer",
    "optimisation_step",
]
