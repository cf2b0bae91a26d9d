"""Active selection: the ensemble's most uncertain candidates are asked next, in rounds, within the budget."""

import pytest
import torch

from torchrl_fusion.data import TrajectoryStorage
from torchrl_fusion.envs import GridNavigationEnv
from torchrl_fusion.feedback import ActiveSelection, most_uncertain
from torchrl_fusion.pipeline import active as active_module
from torchrl_fusion.pipeline import load_config
from torchrl_fusion.pipeline.config import ConfigError
from torchrl_fusion.pipeline.intent import label_episodes


def test_the_most_uncertain_candidates_are_those_the_members_disagree_on_most():
    # Candidate 2: the members' predictions 0 and 4 (spread 2); candidate 0: 1 and 1.5; the others agree.
    predictions = torch.tensor([[1.0, 3.0, 0.0, 7.0], [1.5, 3.0, 4.0, 7.0], [1.25, 3.0, 2.0, 7.0]])
    assert most_uncertain(predictions, 1).tolist() == [2]
    assert most_uncertain(predictions, 3).tolist() == [2, 0, 1]  # ties (1 and 3 agree) keep the candidates' order
    assert most_uncertain(predictions, 0).tolist() == []
    with pytest.raises(ValueError, match=r"\[members >= 2, candidates\]"):
        most_uncertain(predictions[:1], 1)
    with pytest.raises(ValueError, match="cannot pick 5 of 4 candidates"):
        most_uncertain(predictions, 5)
    with pytest.raises(ValueError, match="non-finite return"):
        most_uncertain(predictions.index_put((torch.tensor([0]), torch.tensor([1])), torch.tensor(float("nan"))), 1)
    assert ActiveSelection(rounds=3).per_round(10) == 4
    with pytest.raises(ValueError, match="ActiveSelection.ensemble must be an integer of at least 2"):
        ActiveSelection(ensemble=1)


def test_active_selection_is_a_checked_setting_for_scores_only():
    assert load_config("config", ["intent.active={rounds: 4}"])["intent"]["active"] == {"rounds": 4}
    assert load_config("config")["intent"]["active"] is None  # random selection, and earlier configs compare equal
    with pytest.raises(ConfigError, match="intent.active: ActiveSelection.rounds must be an integer of at least 2"):
        load_config("config", ["intent.active={rounds: 1}"])
    with pytest.raises(ConfigError, match="intent.active"):
        load_config("config", ["intent.active={members: 3}"])
    with pytest.raises(ConfigError, match="takes no pairwise feedback"):
        load_config("config", ["intent.active={}", "intent.feedback=pairwise"])


@pytest.fixture()
def grid_storage(tmp_path):
    storage = TrajectoryStorage(10_000, tmp_path / "trajectories")
    for seed in range(12):
        storage.extend(GridNavigationEnv(start=None, target=(0, 9), seed=seed).rollout(25))
    return storage


def _spread_by_id(config, selection, labelled, candidates, generator, vae):
    """A constructed two-member ensemble whose members' predictions spread by the candidate's episode id."""
    ids = candidates["episode_id"][:, 0].float()
    return torch.stack([ids, -ids])


def test_each_round_asks_for_the_candidates_the_ensemble_disagrees_on_most(grid_storage, tmp_path, monkeypatch):
    """A constructed ensemble whose disagreement is the candidate's episode id: after the random first round, every
    round takes the highest unasked ids."""
    overrides = [f"run.dir={tmp_path}", "intent.episodes=7", "intent.active={rounds: 3, ensemble: 2, updates: 1}"]
    config = load_config("quickstart", overrides)
    rounds = []

    def constructed(config, selection, labelled, candidates, generator, vae):
        rounds.append((labelled["episode_id"][:, 0].tolist(), candidates["episode_id"][:, 0].tolist()))
        return _spread_by_id(config, selection, labelled, candidates, generator, vae)

    monkeypatch.setattr(active_module, "_ensemble_predictions", constructed)
    episodes = label_episodes(config, grid_storage, torch.Generator().manual_seed(0))
    chosen = episodes["episode_id"][:, 0].tolist()
    assert len(chosen) == len(set(chosen)) == 7 and len(rounds) == 2  # 3 + 3 + 1 of the budget of 7
    first = rounds[0][0]  # the first round: three of the random order
    assert len(first) == 3 and set(rounds[0][1]) == set(range(12)) - set(first)
    highest = sorted(set(range(12)) - set(first))[-3:]
    assert set(rounds[1][0]) == set(first) | set(highest)  # round 2 asked for the 3 highest unasked ids
    later = sorted(set(range(12)) - set(rounds[1][0]))[-1:]
    assert sorted(chosen) == sorted(rounds[1][0] + later)
    # Each episode keeps the simulated user's own score of it.
    human = __import__("torchrl_fusion.pipeline.wishes", fromlist=["make_simulated_human"]).make_simulated_human(config)
    assert torch.equal(episodes["score"][:, 0], human.score(episodes)[0])


def test_active_selection_trains_a_real_ensemble_and_is_seeded(grid_storage, tmp_path):
    overrides = [f"run.dir={tmp_path}", "intent.episodes=6", "intent.active={rounds: 2, ensemble: 2, updates: 3}"]
    config = load_config("quickstart", overrides)
    first = label_episodes(config, grid_storage, torch.Generator().manual_seed(0))
    again = label_episodes(config, grid_storage, torch.Generator().manual_seed(0))
    assert first.shape[0] == 6 and torch.equal(first["episode_id"][:, 0], again["episode_id"][:, 0])


def _page_client(app):
    import re

    from starlette.testclient import TestClient

    from torchrl_fusion.labelling.app import TOKEN_HEADER

    client = TestClient(app, base_url="http://127.0.0.1:8000")
    client.headers[TOKEN_HEADER] = re.search(r'name="labelling-token" content="([^"]+)"', client.get("/").text).group(1)
    return client


def _ranked(client, refits: int) -> dict:
    import time

    deadline = time.time() + 120
    while True:
        state = client.get("/api/state", params={"annotator": "ada"}).json()
        if state["order"]["refits"] >= refits and not state["order"]["ranking"]:
            return state
        assert time.time() < deadline and state["order"]["error"] is None, state["order"]
        time.sleep(0.1)


def test_the_labelling_queue_puts_the_most_uncertain_episodes_first_and_a_restart_keeps_it(
    grid_storage, tmp_path, monkeypatch
):
    from torchrl_fusion.labelling import serve

    overrides = [f"run.dir={tmp_path}", "intent.episodes=10", "label.order=active", "label.refit_every=3"]
    config = load_config("quickstart", overrides)
    # A constructed ranking: the unscored episodes by id, highest first.
    monkeypatch.setattr(serve, "_ranking", lambda config, storage: lambda scores, unscored: sorted(unscored)[::-1])
    app, store = serve.build_labelling(config)
    client = _page_client(app)
    drawn = list(store.queue)
    for episode in drawn[:2]:
        client.post("/api/labels", json={"annotator": "ada", "episode_id": episode, "score": 0.5})
    assert store.queue == drawn  # two new scores: not yet
    client.post("/api/labels", json={"annotator": "ada", "episode_id": drawn[2], "score": 0.5})
    state = _ranked(client, 1)
    assert store.queue == drawn[:3] + sorted(drawn[3:])[::-1]
    assert state["next"] == max(drawn[3:]) and state["order"]["every"] == 3
    _, restarted = serve.build_labelling(config)  # the order is saved with the labels
    assert restarted.queue == store.queue
    with pytest.raises(ConfigError, match="pairwise comparisons keep the draw order"):
        serve.build_labelling(load_config("quickstart", [*overrides, "intent.feedback=pairwise"]))
    with pytest.raises(ConfigError, match="label.order must be one of"):
        load_config("quickstart", ["label.order=uncertain"])


def test_the_labelling_queue_is_ranked_by_a_real_ensemble(grid_storage, tmp_path):
    from torchrl_fusion.labelling import build_labelling

    overrides = [f"run.dir={tmp_path}", "intent.episodes=8", "label.order=active", "label.refit_every=2"]
    app, store = build_labelling(load_config("quickstart", overrides))
    client = _page_client(app)
    drawn = list(store.queue)
    for episode, score in zip(drawn[:2], (0.0, 1.0)):
        client.post("/api/labels", json={"annotator": "ada", "episode_id": episode, "score": score})
    _ranked(client, 1)
    assert store.queue[:2] == drawn[:2] and sorted(store.queue) == sorted(drawn)


@pytest.mark.parametrize("active", ["{rounds: 2, ensemble: 2, updates: 2}", "{}"])  # {}: the defaults, a falsy node
def test_the_intent_model_keeps_the_active_choice_and_the_calibration_rebuilds_it(
    grid_storage, tmp_path, monkeypatch, active
):
    from torchrl_fusion.pipeline import fusion_intent, train_intent
    from torchrl_fusion.pipeline.active import active_choice, chosen_episodes
    from torchrl_fusion.pipeline.run import RunDirectory

    overrides = ["intent.episodes=5", "intent.updates=5", "intent.snippet_length=8", f"intent.active={active}"]
    config = load_config("quickstart", [f"run.dir={tmp_path}", *overrides])
    # A constructed ensemble (the real one is trained above): the candidates' ids as their disagreement.
    monkeypatch.setattr(active_module, "_ensemble_predictions", _spread_by_id)
    summary = train_intent(config)
    choice = RunDirectory(config).load_trained("intent")["active_choice"]
    assert summary["labelled_episodes"] == choice["episode_id"].numel() == 5
    again = label_episodes(config, grid_storage, torch.Generator().manual_seed(config["intent"]["seed"]))
    rebuilt = chosen_episodes(choice, grid_storage, 8)  # the same snippets and scores, without choosing again
    assert (rebuilt.exclude("snippet_start") == again.exclude("snippet_start")).all()
    assert active_choice(rebuilt)["snippet_start"].tolist() == choice["snippet_start"].tolist()
    # The calibration reads the kept choice: it neither chooses again nor needs the simulated user.
    monkeypatch.setattr(fusion_intent, "label_episodes", lambda *args: pytest.fail("the episodes were chosen again"))
    monkeypatch.setattr(fusion_intent, "load_task_actor", lambda config: type("Actor", (), {"module": [None]}))
    monkeypatch.setattr(fusion_intent, "load_intent_model", lambda config: None)
    _, episodes, _, _ = fusion_intent.calibration_inputs(config, fusion_intent=False)
    assert (episodes.exclude("snippet_start") == again.exclude("snippet_start")).all()
