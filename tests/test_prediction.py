"""The first-order prediction of a fusion setting's outcome from stored episodes: a hand-worked two-state case, and
the replay of g and T_ψ against the fused actor's own choices in a rollout."""

import pytest
import torch
from torchrl.envs import TransformedEnv
from torchrl.envs.utils import ExplorationType, set_exploration_type

from torchrl_fusion.calibration import predict_greedy_fusion
from torchrl_fusion.evaluation.statistics import rank_correlation
from torchrl_fusion.modules import FusedActor
from torchrl_fusion.testing import LineWorldEnv, linear_q_module
from torchrl_fusion.transforms import DynamicTemperature


def test_a_two_state_problem_by_hand():
    """State A: Q = (1, 0), Q' = (−1, 1); state B: Q = (1, 0), Q' = (−0.1, 0.1); the stored episode takes action 1
    in both. T_φ = 1, T_ψ = max(0.1, 1 / (1 + e^{−10 g})): at A, g = 0 and T_ψ = 0.5, so the fused logits
    (Q / T_φ + Q' / T_ψ)/2 are (−0.5, 1) and the fused action is 1 (task cost 1, intent gain 2); then g = r'(a_1) =
    1 − 0 = 1, T_ψ ≈ 1 at B, logits (0.45, 0.05): the task's action 0 (cost 0, gain 0)."""
    q = torch.tensor([[[1.0, 0.0], [1.0, 0.0]]])
    qi = torch.tensor([[[-1.0, 1.0], [-0.1, 0.1]]])
    legal, valid = torch.ones(1, 2, 2, dtype=torch.bool), torch.ones(1, 2, dtype=torch.bool)
    actions = torch.tensor([[1, 1]])
    p = predict_greedy_fusion(q, qi, legal, valid, actions, t_task=1.0, t_min=0.1, t_max=1.0, slope=10.0)
    assert (p.task_cost, p.intent_gain, p.overturned, p.steps) == (0.5, 1.0, 0.5, 2)
    # A lower T_max keeps the intent's say at B too (T_ψ = 0.1 there): both steps overturned.
    low = predict_greedy_fusion(q, qi, legal, valid, actions, t_task=1.0, t_min=0.1, t_max=0.1, slope=10.0)
    assert low.overturned == 1.0 and low.task_cost == pytest.approx(1.0) and low.intent_gain == pytest.approx(1.1)
    # Padded steps and illegal actions do not count.
    padded_valid = torch.tensor([[True, False]])
    assert predict_greedy_fusion(q, qi, legal, padded_valid, actions, t_task=1.0, t_min=0.1, t_max=1.0).steps == 1
    only_task = legal.clone()
    only_task[..., 1] = False
    assert predict_greedy_fusion(q, qi, only_task, valid, actions, t_task=1.0, t_min=0.1, t_max=0.1).overturned == 0.0


def test_g_and_the_temperature_are_replayed_as_the_transform_tracks_them():
    """Along a greedy rollout of the fused actor, the prediction's fused action is the actor's own at every step."""
    torch.manual_seed(0)
    env = TransformedEnv(LineWorldEnv(length=8, batch_size=[4]), DynamicTemperature(t_min=0.2, t_max=3.0, slope=2.0))
    task, intent = linear_q_module(8, 3, "action_value", seed=0), linear_q_module(8, 3, "intent_action_value", seed=1)
    actor = FusedActor(task, intent, task_temperature=0.4)
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        rollout = env.rollout(12, actor, break_when_any_done=True)
    q, qi = rollout["action_value"], rollout["intent_action_value"]
    legal = rollout["action_mask"]
    actions = rollout["action"].reshape(q.shape[:2])
    valid = torch.ones(q.shape[:2], dtype=torch.bool)
    p = predict_greedy_fusion(q, qi, legal, valid, actions, t_task=0.4, t_min=0.2, t_max=3.0, slope=2.0)
    greedy = q.masked_fill(~legal, -torch.inf).argmax(-1)
    assert p.overturned == pytest.approx(float((actions != greedy).double().mean()))
    taken_cost = (q.masked_fill(~legal, -torch.inf).amax(-1) - q.gather(-1, actions.unsqueeze(-1)).squeeze(-1)).mean()
    assert p.task_cost == pytest.approx(float(taken_cost), rel=1e-5)


def test_rank_correlation():
    assert rank_correlation([1.0, 2.0, 3.0, 4.0], [2.0, 4.0, 6.0, 8.0]) == pytest.approx(1.0)
    assert rank_correlation([1.0, 2.0, 3.0], [3.0, 2.0, 1.0]) == pytest.approx(-1.0)
    assert rank_correlation([1.0, 1.0, 2.0], [1.0, 2.0, 3.0]) == pytest.approx(0.8660254)  # ties share a rank
    assert rank_correlation([1.0, 1.0], [1.0, 2.0]) != rank_correlation([1.0, 1.0], [1.0, 2.0])  # nan: constant
    with pytest.raises(ValueError, match="needs pairs"):
        rank_correlation([1.0], [1.0, 2.0])
