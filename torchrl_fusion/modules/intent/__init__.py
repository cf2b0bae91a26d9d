"""The intent model: action encoding, FiLM, the RUDDER cell and the IntentLSTM module."""

from torchrl_fusion.modules.intent.continuous import (
    ActionFiLM,
    CandidateStateUpdate,
    ContinuousIntentLSTM,
    action_bounds,
)
from torchrl_fusion.modules.intent.film import FiLM, action_encoding_size, repeated_one_hot
from torchrl_fusion.modules.intent.intent_lstm import IntentLSTM, IntentStateUpdate
from torchrl_fusion.modules.intent.keys import IntentKeys
from torchrl_fusion.modules.intent.redistribution import RewardRedistribution, redistribute_rewards
from torchrl_fusion.modules.intent.rudder_cell import RUDDERCell, rudder_scan

__all__ = [
    "ActionFiLM",
    "CandidateStateUpdate",
    "ContinuousIntentLSTM",
    "action_bounds",
    "FiLM",
    "IntentKeys",
    "IntentLSTM",
    "IntentStateUpdate",
    "RUDDERCell",
    "RewardRedistribution",
    "action_encoding_size",
    "redistribute_rewards",
    "repeated_one_hot",
    "rudder_scan",
]
