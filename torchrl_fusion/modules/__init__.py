"""Policies, fusion operators and the fused actor."""

from torchrl_fusion.modules.continuous_actor import ContinuousFusedActor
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
from torchrl_fusion.modules.gaussian_fusion import (
    ContinuousFusionKeys,
    GaussianPolicyFusion,
    geometric_gaussian_fusion,
    squash_action,
    tempered_gaussian,
)
from torchrl_fusion.modules.intent import (
    ActionFiLM,
    CandidateStateUpdate,
    ContinuousIntentLSTM,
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
from torchrl_fusion.modules.sampled_fusion import CandidateSampler, SampledPolicyFusion
from torchrl_fusion.modules.task_budget import TaskAdvantageBudget
from torchrl_fusion.modules.temperature import ConstantTemperatureSchedule, SigmoidTemperatureSchedule
from torchrl_fusion.modules.vae import VAE, VAEMeanEncoder

__all__ = [
    "ActionFiLM",
    "CandidateSampler",
    "CandidateStateUpdate",
    "ContinuousFusedActor",
    "ContinuousFusionKeys",
    "ContinuousIntentLSTM",
    "GaussianPolicyFusion",
    "SampledPolicyFusion",
    "geometric_gaussian_fusion",
    "squash_action",
    "tempered_gaussian",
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
    "TaskAdvantageBudget",
    "TaskOnlyFusion",
    "VAE",
    "VAEMeanEncoder",
    "boltzmann_log_prob",
    "make_fusion_operator",
    "normalized_entropy",
    "policy_entropy",
    "register_fusion_operator",
]
