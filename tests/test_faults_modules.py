"""Faults at the module layer: values at the edge of floating point, NaN inputs, non-finite scores.

Each test names the probe it answers (what main did before, under the same input).
"""

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs import Compose, InitTracker, TransformedEnv

from torchrl_fusion.modules import FusedActor, IntentLSTM, PolicyFusion, boltzmann_log_prob
from torchrl_fusion.objectives import RUDDERLoss
from torchrl_fusion.testing import LineWorldEnv, linear_q_module, marker_episodes
from torchrl_fusion.transforms import DynamicTemperature


def test_huge_finite_action_values_stay_finite():
    """Before: finite Q = ±3e38 gave Q / T = ±inf, NaN log-probabilities and action 0 by accident."""
    q = torch.tensor([[-3e38, 3e38, 0.0], [1.0, 2.0, 3.0]])
    log_prob = boltzmann_log_prob(q, 0.05)
    assert not log_prob.isnan().any() and log_prob[0, 1] == 0 and torch.isneginf(log_prob[0, [0, 2]]).all()
    torch.testing.assert_close(log_prob[1], torch.log_softmax(q[1] / 0.05, -1))  # ordinary rows unchanged
    fused = PolicyFusion(0.05, intent_temperature=1.0)(
        TensorDict({"action_value": q, "intent_action_value": torch.tensor([[0.0, 1.0, 0.5], [0.0, 0.0, 1.0]])}, [2])
    )
    assert fused["action"].tolist() == [1, 2] and not fused["fused_log_prob"].isnan().any()


def test_a_nan_observation_is_an_error_naming_it_not_nan_intent_values():
    """Before: a NaN observation gave NaN intent values, and the fused actor acted on them unchecked."""
    intent = IntentLSTM(num_features=8, num_actions=3)
    env = TransformedEnv(
        LineWorldEnv(length=8, batch_size=[2]),
        Compose(InitTracker(), DynamicTemperature(t_min=1.0, t_max=10.0), intent.make_tensordict_primer()),
    )
    actor = FusedActor(linear_q_module(8, 3, "action_value"), intent, task_temperature=0.4)
    state = env.reset()
    state["observation"][1, 3] = float("nan")
    with pytest.raises(ValueError, match="observation 'observation' holds NaN or Inf"):
        actor(state)
    task_only = FusedActor(
        linear_q_module(8, 3, "action_value"),
        linear_q_module(8, 3, "intent_action_value", seed=1),
        task_temperature=0.4,
    )
    with pytest.raises(ValueError, match=r"'action_value' contains a non-finite value \(nan\) at index \(1, \d\)"):
        task_only(state)


def test_a_nan_score_is_named_by_its_episode_id():
    """Before: a NaN score was reported as "changes within episode 59" (a batch row, not the id)."""
    episodes = marker_episodes(3, generator=torch.Generator().manual_seed(5))
    episodes["episode_id"] = torch.tensor([[7], [59], [8]]).expand(3, episodes.shape[1]).clone()
    episodes["score"][1] = float("nan")
    with pytest.raises(ValueError, match=r"is not finite in episode 59 \(batch row 1\)"):
        RUDDERLoss(IntentLSTM(8, 4))(episodes)
