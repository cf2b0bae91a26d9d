"""Early stopping of the intent stage on held-out labelled episodes (``intent.holdout``)."""

import pytest
import torch

from torchrl_fusion.data import TrajectoryStorage
from torchrl_fusion.envs import GridNavigationEnv
from torchrl_fusion.evaluation.statistics import rank_correlation
from torchrl_fusion.objectives import HeldOut, held_out_loss
from torchrl_fusion.pipeline import load_config
from torchrl_fusion.pipeline.config import ConfigError
from torchrl_fusion.pipeline.factories import make_intent_loss
from torchrl_fusion.pipeline.intent import label_episodes, load_intent_model, train_intent


def test_the_split_holds_out_its_share_and_keeps_one_to_train_on():
    for count, fraction, held in [(10, 0.2, 2), (3, 0.5, 2), (2, 0.9, 1), (5, 0.01, 1)]:
        train, out = HeldOut(fraction=fraction).split(count, torch.Generator().manual_seed(0))
        assert len(out) == held and len(train) == count - held
        assert sorted(torch.cat([train, out]).tolist()) == list(range(count))
    first = HeldOut().split(50, torch.Generator().manual_seed(3))
    again = HeldOut().split(50, torch.Generator().manual_seed(3))
    assert all(torch.equal(a, b) for a, b in zip(first, again))


def test_bad_settings_are_named():
    for kwargs, match in [
        ({"fraction": 0.0}, "fraction"),
        ({"fraction": 1.0}, "fraction"),
        ({"every": 0}, "every"),
        ({"criterion": "auc"}, "criterion must be 'loss' or 'ranking'"),
    ]:
        with pytest.raises(ValueError, match=match):
            HeldOut(**kwargs)
    with pytest.raises(ValueError, match="at least 2"):
        HeldOut().split(1, torch.Generator())
    with pytest.raises(ConfigError, match=r"intent\.holdout: fraction must lie in \(0, 1\)"):
        load_config("quickstart", ["intent.holdout={fraction: 2}"])
    with pytest.raises(ConfigError, match=r"intent\.holdout"):
        load_config("quickstart", ["intent.holdout={patience: 3}"])
    with pytest.raises(ConfigError, match="criterion=ranking ranks held-out scored episodes"):
        load_config("quickstart", ["intent.feedback=pairwise", "intent.holdout={criterion: ranking}"])


@pytest.mark.parametrize("criterion", ["loss", "ranking"])
def test_the_published_weights_are_those_at_the_best_held_out_measure(tmp_path, criterion):
    storage = TrajectoryStorage(10_000, tmp_path / "run" / "trajectories")
    for seed in range(12):
        storage.extend(GridNavigationEnv(start=None, target=(0, 9), seed=seed).rollout(25))
    overrides = [
        f"run.dir={tmp_path / 'run'}",
        "intent.episodes=10",
        "intent.updates=60",
        "env.registration.start=null",
        f"intent.holdout={{fraction: 0.3, every: 20, criterion: {criterion}}}",
    ]
    config = load_config("quickstart", overrides)
    summary = train_intent(config)
    assert summary["holdout_examples"] == 3 and summary["labelled_episodes"] == 10  # every labelled one is counted
    assert summary["holdout_best_update"] in (20, 40, 60)
    # The same held-out episodes, drawn as the stage draws them: the published model's loss on them is the best one.
    seed = config["intent"]["seed"]
    data = label_episodes(config, storage, torch.Generator().manual_seed(seed))
    _, held = HeldOut(fraction=0.3, every=20).split(data.shape[0], torch.Generator().manual_seed(seed + 1))
    loss = make_intent_loss(config, load_intent_model(config))
    if criterion == "loss":
        measured = held_out_loss(loss, data[held])
    else:  # minus Spearman's rho of the predicted returns with the held-out scores
        measured = -rank_correlation(loss.predicted_returns(data[held]).tolist(), data[held]["score"][:, 0].tolist())
    assert measured == pytest.approx(summary["holdout_best"], rel=1e-5)
