"""Loss modules and optimisation settings."""

from torchrl_fusion.objectives.fitted_q import FittedQEvaluationLoss
from torchrl_fusion.objectives.optim import (
    RUDDER_AUTHORS_CODE,
    RUDDER_PAPER,
    VAE_PAPER,
    OptimConfig,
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
    "OptimConfig",
    "RUDDERLoss",
    "VAELoss",
    "make_optimizer",
    "optimisation_step",
]
