"""Edge cases: one-step episodes, ties, a single legal action, an empty storage."""

import pytest
import torch
from tensordict import TensorDict

from torchrl_fusion.data import TrajectoryStorage
from torchrl_fusion.envs import GridNavigationEnv
from torchrl_fusion.modules import IntentLSTM, PolicyFusion
from torchrl_fusion.objectives import RUDDERLoss


def test_episodes_of_length_one():
    env = GridNavigationEnv(start=(0, 8))  # one step down reaches the target (0, 9)
    episode = env.rollout(5, lambda td: td.set("action", torch.tensor(1)))
    assert episode.shape == (1,)
    storage = TrajectoryStorage(100)
    storage.extend(episode)
    batch = storage.sample_episodes(1)
    assert batch["mask"].tolist() == [[True]]
    batch = TensorDict(
        observation=torch.randn(2, 1, 8),
        action=torch.zeros(2, 1, dtype=torch.long),
        mask=torch.ones(2, 1, dtype=torch.bool),
        score=torch.ones(2, 1),
        batch_size=[2, 1],
    )
    losses = RUDDERLoss(IntentLSTM(8, 4))(batch)
    assert torch.isfinite(torch.stack([losses[k] for k in losses.keys() if k.startswith("loss_")])).all()
    assert losses["loss_lookahead"].item() == 0.0  # no step has a successor δ = 3 steps later


def test_ties_and_single_legal_action():
    td = TensorDict(
        action_value=torch.zeros(3, 4),
        intent_action_value=torch.zeros(3, 4),
        action_mask=torch.tensor([[True] * 4, [False, True, True, False], [False, False, False, True]]),
        batch_size=[3],
    )
    PolicyFusion(1.0, intent_temperature=1.0)(td)
    # Ties go to the first legal action, deterministically; a single legal action is always chosen.
    assert td["action"].tolist() == [0, 1, 3]
    assert td["fused_log_prob"][2, 3].item() == 0.0


def test_empty_storage():
    storage = TrajectoryStorage(100)
    with pytest.raises(ValueError, match="cannot sample 1 episodes: 0 episodes are stored"):
        storage.sample_episodes(1)
    with pytest.raises(ValueError, match="unknown episode ids"):
        storage.episodes([0])
