"""Policies, fusion operators and the fused actor."""

from torchrl_fusion.modules.fused_actor import FusedActor, PolicyFusion
from torchrl_fusion.modules.fusion import (
    FUSION_OPERATORS,
    EntropyThresholdFusion,
    EntropyWeightedFusion,
    FusionOperator,
    GeometricFusion,
    IntentOnlyFusion,
    MixtureFusion,
    ProductFusion,
    TaskOnlyFusion,
    make_fusion_operator,
    register_fusion_operator,
)
from torchrl_fusion.modules.intent import (
    FiLM,
    IntentKeys,
    IntentLSTM,
    IntentStateUpdate,
    RewardRedistribution,
    RUDDERCell,
    action_encoding_size,
    redistribute_rewards,
    repeated_one_hot,
)
from torchrl_fusion.modules.keys import FusionKeys
from torchrl_fusion.modules.policies import boltzmann_log_prob, normalized_entropy, policy_entropy
from torchrl_fusion.modules.temperature import ConstantTemperatureSchedule, SigmoidTemperatureSchedule
from torchrl_fusion.modules.vae import VAE, VAEMeanEncoder

__all__ = [
    "FUSION_OPERATORS",
    "FiLM",
    "IntentKeys",
    "IntentLSTM",
    "IntentStateUpdate",
    "RUDDERCell",
    "RewardRedistribution",
    "action_encoding_size",
    "redistribute_rewards",
    "repeated_one_hot",
    "EntropyThresholdFusion",
    "EntropyWeightedFusion",
    "FusedActor",
    "FusionKeys",
    "FusionOperator",
    "GeometricFusion",
    "IntentOnlyFusion",
    "MixtureFusion",
    "PolicyFusion",
    "ProductFusion",
    "ConstantTemperatureSchedule",
    "SigmoidTemperatureSchedule",
    "TaskOnlyFusion",
    "VAE",
    "VAEMeanEncoder",
    "boltzmann_log_prob",
    "make_fusion_operator",
    "normalized_entropy",
    "policy_entropy",
    "register_fusion_operator",
]
