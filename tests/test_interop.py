"""A policy and episodes from outside torchrl_fusion: torchrl replay buffers and Minari datasets in and out (round
trips), bad input named, and a DQN trained by a plain torchrl script (written here) personalised end to end."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictSequential
from torch import nn
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs.utils import ExplorationType
from torchrl.modules import MLP, EGreedyModule, QValueActor
from torchrl.objectives import DQNLoss, SoftUpdate

from torchrl_fusion.data import TrajectoryStorage
from torchrl_fusion.envs.registrations import grid
from torchrl_fusion.interop import (
    export_minari,
    export_replay_buffer,
    import_episodes,
    load_policy_weights,
    policy_sha256,
    read_minari,
    read_replay_buffer,
)
from torchrl_fusion.pipeline import load_config, run_pipeline, train_task
from torchrl_fusion.pipeline.config import ConfigError

REPO = Path(__file__).resolve().parents[1]
GRID = dict(start=None)  # the 10×10 grid from random cells: episodes of every length


def _grid_episodes(num_envs=3, steps=40, seed=0):
    """Random-policy steps of a small grid in torchrl's layout, one sub-environment after another (flat)."""
    env = grid(**GRID).make_env(num_envs, seed)
    return env.rollout(steps, break_when_any_done=False).reshape(-1)


def _stored(storage: TrajectoryStorage) -> TensorDict:
    return storage.buffer.storage[: storage.num_steps].to_tensordict()


def _assert_same(a: TrajectoryStorage, b: TrajectoryStorage, score="score"):
    assert len(a) == len(b) and torch.equal(a.episode_lengths, b.episode_lengths)
    x, y = _stored(a), _stored(b)
    assert set(x.keys(True, True)) == set(y.keys(True, True))
    for key in x.keys(True, True):
        assert torch.equal(x.get(key), y.get(key)), key
    assert a.scores(score) == b.scores(score)


@pytest.fixture()
def scored(tmp_path):
    storage = import_episodes(_grid_episodes(), grid(**GRID), tmp_path / "source")
    storage.set_scores(storage.episode_ids, torch.linspace(-1, 1, len(storage)))
    return storage


def test_replay_buffer_round_trip_keeps_episodes_and_scores(scored, tmp_path):
    buffer = export_replay_buffer(scored, tmp_path / "buffer", slice_len=4, batch_size=16)
    sample = buffer.sample()
    assert sample.shape == (16,) and "episode_id" in sample.keys()  # slices of episodes, torchrl's SliceSampler
    back = import_episodes(read_replay_buffer(tmp_path / "buffer"), grid(**GRID), tmp_path / "back")
    _assert_same(scored, back)


def test_minari_round_trip_keeps_episodes_and_scores(scored, tmp_path):
    pytest.importorskip("minari")
    dataset = export_minari(scored, grid(**GRID), "fusion/grid-v0", tmp_path / "minari")
    assert dataset.total_episodes == len(scored)
    back = import_episodes(read_minari("fusion/grid-v0", tmp_path / "minari"), grid(**GRID), tmp_path / "back")
    _assert_same(scored, back)  # the action mask, the cell and the wish's signals travel as infos


def test_a_collectors_interleaved_buffer_is_regrouped_and_unfinished_trajectories_left_out(tmp_path):
    env = grid(**GRID).make_env(2, 0)
    data = env.rollout(30, break_when_any_done=False)  # [2, 30]: both envs end mid-episode
    ids = torch.cumsum(data["next", "done"].squeeze(-1).long(), -1) - data["next", "done"].squeeze(-1).long()
    data.set(("collector", "traj_ids"), ids * 2 + torch.arange(2).unsqueeze(-1))  # unique per env and episode
    buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(100))
    buffer.extend(data.transpose(0, 1).reshape(-1))  # time-major: the two envs' steps interleave
    buffer.dumps(tmp_path / "buffer")
    steps = read_replay_buffer(tmp_path / "buffer")
    storage = import_episodes(steps, grid(**GRID))
    complete = int(data["next", "done"].sum())
    assert len(storage) == complete
    first = data[0][: int(data[0]["next", "done"].squeeze(-1).nonzero()[0]) + 1]
    assert torch.equal(storage.episodes([0])[0]["observation"][: first.shape[0]], first["observation"])


def test_signals_a_transform_derives_are_recomputed(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(REPO / "examples"))
    from cartpole_wish import cartpole

    registration = cartpole(max_steps=30)
    steps = registration.make_env(1, 0).rollout(90, break_when_any_done=False).reshape(-1)
    plain = steps.exclude("cart_position", "cart_right", ("next", "cart_position"), ("next", "cart_right"))
    storage = import_episodes(plain, registration)
    n = storage.num_steps
    assert torch.equal(_stored(storage)["next", "cart_right"], steps["next", "cart_right"][:n])
    assert torch.equal(_stored(storage)["cart_position"], steps["cart_position"][:n])


def test_bad_episodes_are_refused_with_the_reason(tmp_path):
    steps = _grid_episodes()
    registration = grid(**GRID)
    with pytest.raises(ValueError, match=r"lacks \['next/reward'\]"):
        import_episodes(steps.exclude(("next", "reward")), registration)
    no_end = steps.clone()
    no_end["next", "done"].zero_()
    no_end["next", "terminated"].zero_()
    no_end["next", "truncated"].zero_()
    with pytest.raises(ValueError, match="no step ends an episode"):
        import_episodes(no_end, registration)
    wrong = steps.clone()
    wrong["action"] = wrong["action"] + 4  # the grid has 4 actions
    with pytest.raises(ValueError, match="another action space"):
        import_episodes(wrong, registration)
    with pytest.raises(ValueError, match=r"'observation' has shape \(2, 2\) per step, the env's spec \(4,\)"):
        import_episodes(steps.clone().set("observation", steps["observation"].reshape(-1, 2, 2)), registration)
    with pytest.raises(ValueError, match=r"lacks 'in_desired'"):  # the grid's env computes it: not recomputable
        import_episodes(steps.exclude("in_desired", ("next", "in_desired")), registration)
    scored = steps.clone()
    scored.set("score", torch.arange(steps.shape[0]).float())
    with pytest.raises(ValueError, match="changes within an episode"):
        import_episodes(scored, registration)
    pytest.importorskip("minari")
    with pytest.raises(FileNotFoundError, match="nothing is downloaded"):
        read_minari("user/absent-v0", tmp_path / "no_datasets")
    import_episodes(steps, registration, tmp_path / "taken")
    with pytest.raises(FileExistsError, match="already holds"):
        import_episodes(steps, registration, tmp_path / "taken")


def test_a_replay_buffer_that_needs_unpickling_is_refused(tmp_path):
    buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(100))
    buffer.extend(_grid_episodes())
    buffer.dumps(tmp_path / "buffer")
    (tmp_path / "buffer" / "storage" / "extra.pkl").write_bytes(b"\x80\x04N.")
    with pytest.raises(ValueError, match=r"extra.pkl.*nothing is unpickled"):
        read_replay_buffer(tmp_path / "buffer")
    (tmp_path / "buffer" / "storage" / "extra.pkl").unlink()
    meta = tmp_path / "buffer" / "storage" / "meta.json"
    content = json.loads(meta.read_text())
    content["note"] = {"type": "NonTensorData", "is_non_tensor": True}
    meta.write_text(json.dumps(content))
    with pytest.raises(ValueError, match="'note' is not a tensor"):
        read_replay_buffer(tmp_path / "buffer")
    with pytest.raises(FileNotFoundError, match="not a torchrl replay buffer"):
        read_replay_buffer(tmp_path)


def _plain_actor(num_cells=(32,)):
    return QValueActor(
        MLP(in_features=4, out_features=4, num_cells=list(num_cells), activation_class=nn.ReLU),
        in_keys=["observation"],
        spec=grid(**GRID).make_env(1, 0).action_spec[0],
    )


def test_policy_weights_load_from_a_state_dict_or_a_memmap_and_mismatches_are_named(tmp_path):
    trained, fresh = _plain_actor(), _plain_actor()
    torch.save(trained.state_dict(), tmp_path / "actor.pt")
    torch.save(trained.module[0].module.state_dict(), tmp_path / "network.pt")
    TensorDict.from_module(trained).memmap(tmp_path / "memmap")
    for source in ("actor.pt", "network.pt", "memmap"):
        target = _plain_actor()
        digest = load_policy_weights(target, tmp_path / source)
        assert digest == policy_sha256(tmp_path / source) and len(digest) == 64
        assert all(torch.equal(a, b) for a, b in zip(trained.state_dict().values(), target.state_dict().values()))
    assert not all(torch.equal(a, b) for a, b in zip(trained.state_dict().values(), fresh.state_dict().values()))
    with pytest.raises(ValueError, match=r"have shapes .* \(set task.network or task.hidden\)"):
        load_policy_weights(_plain_actor((16,)), tmp_path / "actor.pt")
    torch.save({"something": torch.zeros(1)}, tmp_path / "other.pt")
    with pytest.raises(ValueError, match="does not fit the task network: missing"):
        load_policy_weights(_plain_actor(), tmp_path / "other.pt")
    torch.save({"weights": object()}, tmp_path / "pickled.pt")
    with pytest.raises(ValueError, match="weights_only=True"):
        load_policy_weights(_plain_actor(), tmp_path / "pickled.pt")


def _train_plain_torchrl_dqn(out: Path, frames: int = 1200):
    """A user's own DQN script, plain torchrl (no torchrl_fusion training code): collector, ε-greedy, DQNLoss,
    replay buffer; it saves the actor's weights and its replay buffer (every collected step)."""
    torch.manual_seed(0)
    actor = _plain_actor()
    explore = EGreedyModule(actor.spec, eps_init=1.0, eps_end=0.1, annealing_num_steps=frames)
    policy = TensorDictSequential(actor, explore)
    collector = Collector(
        lambda: grid(**GRID).make_env(4, 0),
        policy,
        frames_per_batch=80,
        total_frames=frames,
        exploration_type=ExplorationType.RANDOM,
    )
    buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(frames), batch_size=64)
    loss = DQNLoss(actor, action_space=actor.spec, delay_value=True)
    updater = SoftUpdate(loss, eps=0.95)
    optimizer = torch.optim.Adam(loss.parameters(), lr=1e-3)
    for data in collector:
        buffer.extend(data.reshape(-1))
        explore.step(data.numel())
        for _ in range(8):
            value = loss(buffer.sample())["loss"]
            optimizer.zero_grad()
            value.backward()
            optimizer.step()
            updater.step()
    collector.shutdown()
    out.mkdir(parents=True, exist_ok=True)
    torch.save(actor.state_dict(), out / "dqn.pt")
    buffer.dumps(out / "replay_buffer")
    return actor


def test_a_dqn_trained_by_a_plain_torchrl_script_is_personalised_end_to_end(tmp_path):
    _train_plain_torchrl_dqn(tmp_path / "user")
    overrides = [
        f"run.dir={tmp_path / 'run'}",
        "env.registration.start=null",
        "env.num_envs=4",
        "task.hidden=[32]",
        f"task.policy={tmp_path / 'user' / 'dqn.pt'}",
        f"task.episodes={{format: replay_buffer, path: {tmp_path / 'user' / 'replay_buffer'}}}",
        "task.eval_episodes=4",
        "intent.episodes=all",
        "intent.updates=20",
        "morl.updates=20",
        "evaluate.seeds=1",
        "evaluate.episodes=4",
        "evaluate.num_envs=4",
        "fusion.calibration.fitted_updates=60",  # the predicted front at a test's scale (3000 updates by default)
        "fusion.continuation_updates=60",  # the continuation values the front compares (intent_values: auto)
    ]
    config = load_config("config", overrides)
    summary = run_pipeline(config, log=lambda *_: None)
    results = json.loads((tmp_path / "run" / "evaluation" / "results.json").read_text())["results"]
    assert set(results) == {"dqn", "rudder", "morl", "static", "dynamic"} and "dynamic" in summary["table"]
    payload = torch.load(tmp_path / "run" / "checkpoints" / "task.pt", weights_only=True)
    imported = payload["state"]["imported"]
    assert imported["sha256"] == policy_sha256(tmp_path / "user" / "dqn.pt")
    assert payload["config"]["task"]["policy"] == str(tmp_path / "user" / "dqn.pt")
    # The evaluated DQN is the user's: its weights, unchanged.
    user = torch.load(tmp_path / "user" / "dqn.pt", weights_only=True)
    assert all(torch.equal(user[k], payload["state"]["actor"][k]) for k in user)
    # Again: nothing to do; with another policy in the same run directory: refused.
    assert train_task(config)["resumed"]
    torch.save(_plain_actor().state_dict(), tmp_path / "other.pt")
    with pytest.raises(FileExistsError, match="holds another task policy"):
        train_task(load_config("config", [*overrides, f"task.policy={tmp_path / 'other.pt'}"]))


def test_the_task_stage_imports_a_minari_dataset_and_pins_the_policy(tmp_path, scored):
    pytest.importorskip("minari")
    export_minari(scored, grid(**GRID), "user/grid-v0", tmp_path / "minari")
    torch.save(_plain_actor().state_dict(), tmp_path / "dqn.pt")
    base = [
        "env.registration.start=null",
        "task.hidden=[32]",
        "task.eval_episodes=2",
        f"task.policy={tmp_path / 'dqn.pt'}",
        f"task.episodes={{format: minari, dataset_id: user/grid-v0, path: {tmp_path / 'minari'}}}",
    ]
    summary = train_task(load_config("config", [f"run.dir={tmp_path / 'run'}", *base]))
    assert summary["stored_episodes"] == len(scored)
    stored = TrajectoryStorage.load(tmp_path / "run" / "trajectories")
    assert stored.scores("imported") == scored.scores("score")
    # ... and back out through the recipe, with those scores.
    subprocess.run(
        [sys.executable, str(REPO / "recipes" / "export_episodes.py"), str(tmp_path / "run"), "replay_buffer",
         str(tmp_path / "exported")],
        check=True, capture_output=True, cwd=REPO,
    )  # fmt: skip
    again = import_episodes(read_replay_buffer(tmp_path / "exported"), grid(**GRID))
    assert again.scores("score") == scored.scores("score") and again.num_steps == scored.num_steps
    with pytest.raises(ValueError, match="not task.policy_sha256"):
        train_task(load_config("config", [f"run.dir={tmp_path / 'pinned'}", *base, "task.policy_sha256=" + "0" * 64]))
    with pytest.raises(ConfigError, match="task.policy and task.episodes go together"):
        load_config("config", [f"task.policy={tmp_path / 'dqn.pt'}"])
    with pytest.raises(ConfigError, match="needs task.episodes.dataset_id"):
        load_config("config", [*base[:-1], "task.episodes={format: minari}"])
    shutil.rmtree(tmp_path / "run")


def test_the_python_api_personalises_the_plain_dqn_and_the_fused_actor_runs_in_a_torchrl_collector(tmp_path):
    from torchrl_fusion.personalise import Personalisation

    _train_plain_torchrl_dqn(tmp_path / "user", frames=400)
    run = Personalisation(
        tmp_path / "run",
        registration={"_target_": "torchrl_fusion.envs.registrations.grid", "start": None},
        wish="preference",
        policy=tmp_path / "user" / "dqn.pt",
        episodes={"format": "replay_buffer", "path": str(tmp_path / "user" / "replay_buffer")},
        overrides=[
            "task.hidden=[32]",
            "task.eval_episodes=2",
            "intent.episodes=all",
            "intent.updates=10",
            "fusion.calibration.fitted_updates=60",  # the predicted front at a test's scale
            "fusion.continuation_updates=60",  # the continuation values the front compares (intent_values: auto)
        ],
    )
    assert run.task()["stored_episodes"] > 0 and run.intent()["labelled_episodes"] > 0
    actor, transforms = run.fused_actor()
    assert "DynamicTemperature" in repr(transforms)
    collector = Collector(run.make_env(num_envs=2, seed=0), actor, frames_per_batch=40, total_frames=40)
    batch = next(iter(collector))
    collector.shutdown()
    assert batch["action"].shape == (2, 20) and (batch["next", "intent_temperature"] > 0).all()
    evaluation = run.evaluate(["evaluate.methods=[dqn,dynamic]", "evaluate.seeds=1", "evaluate.episodes=2"])
    assert "| dynamic |" in evaluation["table"] and any("retention" in line for line in evaluation["verdict"])
