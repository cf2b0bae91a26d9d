"""Fusion settings from stored data alone (no environment step): :func:`calibrate_fusion`, and what a setting will
cost and gain, predicted along the stored episodes: :func:`predict_greedy_fusion` (first order) and
:func:`predict_retention` (least-squares or fitted Q evaluation of the fused policy) and :func:`fitted_policy_values`
(several policies at once, within the evaluation's horizon) and :func:`linear_policy_values` (the same in closed
form, on random features), and the choice among candidate settings by that
prediction: :func:`predicted_front`, :func:`choose_by_prediction`; and an intent value under the task policy's
continuation: :func:`fit_continuation_intent`; for continuous actions, :func:`calibrate_continuous_fusion`."""

from torchrl_fusion.calibration.continuation import ContinuationIntent, fit_continuation_intent
from torchrl_fusion.calibration.continuous import (
    calibrate_continuous_fusion,
    squashed_entropy_per_dim,
    stored_candidate_values,
)
from torchrl_fusion.calibration.horizon_value import (
    IndependentMLPs,
    RandomStepsToGo,
    fitted_policy_values,
    policy_value_ensemble,
)
from torchrl_fusion.calibration.least_squares import least_squares_policy_value, output_layer_features, stored_features
from torchrl_fusion.calibration.linear_value import linear_policy_values, lstd_weights, random_relu_features
from torchrl_fusion.calibration.policy_value import PolicyValueEstimate, fitted_policy_value, predict_retention
from torchrl_fusion.calibration.prediction import (
    FusionPrediction,
    predict_greedy_fusion,
    replay_fused_log_prob,
    shifted_intent_reward,
)
from torchrl_fusion.calibration.selection import (
    ADHERENCE_ESTIMATORS,
    CANDIDATE_QUANTILES,
    CandidatePrediction,
    choose_by_prediction,
    predicted_front,
)
from torchrl_fusion.calibration.stored_values import stored_action_values
from torchrl_fusion.calibration.temperatures import DEFAULT_RULES, RULES_CHOSEN_ON, FusionCalibration, calibrate_fusion
from torchrl_fusion.calibration.transitions import greedy_probabilities

__all__ = [
    "ADHERENCE_ESTIMATORS",
    "CANDIDATE_QUANTILES",
    "CandidatePrediction",
    "ContinuationIntent",
    "DEFAULT_RULES",
    "RULES_CHOSEN_ON",
    "FusionCalibration",
    "FusionPrediction",
    "IndependentMLPs",
    "PolicyValueEstimate",
    "RandomStepsToGo",
    "calibrate_continuous_fusion",
    "calibrate_fusion",
    "choose_by_prediction",
    "fit_continuation_intent",
    "fitted_policy_value",
    "fitted_policy_values",
    "greedy_probabilities",
    "least_squares_policy_value",
    "linear_policy_values",
    "lstd_weights",
    "output_layer_features",
    "policy_value_ensemble",
    "predict_greedy_fusion",
    "predicted_front",
    "predict_retention",
    "random_relu_features",
    "replay_fused_log_prob",
    "shifted_intent_reward",
    "squashed_entropy_per_dim",
    "stored_candidate_values",
    "stored_features",
    "stored_action_values",
]
