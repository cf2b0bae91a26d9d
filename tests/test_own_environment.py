"""What a new user meets first on their own environment: retention for returns of any sign, the verdict every
evaluation prints, the DQN checked alone, ``intent.episodes`` as "all" or a fraction, ``run.inherit`` in the
quickstart, an env whose only observation is not called "observation", and a wish with its own name and targets."""

import json
from pathlib import Path

import pytest
import torch
from tensordict import TensorDict
from test_user_env import TINY
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from torchrl_fusion.envs import EnvRegistration, Metric, mean_signal_metric
from torchrl_fusion.pipeline import load_config, run_pipeline, train_intent, train_task
from torchrl_fusion.pipeline.cli import run_stage
from torchrl_fusion.pipeline.config import ConfigError, apply_overrides
from torchrl_fusion.pipeline.evaluation import evaluate
from torchrl_fusion.pipeline.factories import make_q_network, registration
from torchrl_fusion.pipeline.reporting import wish_label
from torchrl_fusion.pipeline.stages import EVALUATE
from torchrl_fusion.pipeline.verdicts import pattern_check, retention, target_verdict, verdict_block
from torchrl_fusion.pipeline.wishes import make_wish, wish_name, wish_targets

CORRIDOR = [
    "env.registration={_target_: test_user_env.corridor}",
    "env.num_envs=4",
    "intent.wish={_target_: torchrl_fusion.feedback.EpisodeScoreWish, score_fn: test_user_env.steps_on_the_left}",
]


def _config(run_dir, *overrides):
    config = load_config("config", [f"run.dir={run_dir}", *TINY])
    return apply_overrides(config, [*CORRIDOR, *overrides])


def _rows(scores, adherence):
    return [{"score": s, "left_percent": a} for s, a in zip(scores, adherence)]


def test_retention_holds_for_negative_returns():
    assert retention(190.0, 200.0) == pytest.approx(0.95)  # the ratio, where DQN's return is positive
    assert retention(-150.0, -100.0) == pytest.approx(0.5)  # −150 / −100 = 1.5 would read as "met"
    assert retention(-90.0, -100.0) == pytest.approx(1.1)
    assert retention(-100.0, -80.0, floor=-500.0) == pytest.approx(400 / 420)
    assert retention(1.0, 0.0) is None and retention(-600.0, -700.0, floor=-500.0) is None
    config = load_config("config", ["run.dir=unused", *TINY])
    config = apply_overrides(config, CORRIDOR)
    lost = {"per_seed": {"dqn": _rows([-100.0, -101.0, -99.0], [0, 0, 0]), "dynamic": _rows([-150.0] * 3, [0, 0, 0])}}
    line = pattern_check(config, lost)[0]
    assert line.startswith("dynamic keeps the task: retention") and "0.50" in line and line.endswith("missed (3 seeds)")
    kept = {
        "per_seed": {"dqn": _rows([-100.0, -101.0, -99.0], [0] * 3), "dynamic": _rows([-99.0, -100.0, -98.0], [0] * 3)}
    }
    assert pattern_check(config, kept)[0].endswith("— met (3 seeds)")
    # A floor far below a failed episode's return flatters a policy that never succeeds: the floor-free figure shows.
    floored = apply_overrides(config, ["intent.wish.targets={score_floor: -10000.0}"])
    stuck = {"per_seed": {"dqn": _rows([-13.0] * 3, [0] * 3), "dynamic": _rows([-100.0] * 3, [0] * 3)}}
    line = pattern_check(floored, stuck)[0]
    assert (
        "above -10000) 0.991" in line and "— met (without the floor, the return kept relative to DQN's: -5.692" in line
    )


def test_a_wish_carries_its_own_name_and_targets():
    config = load_config("config", ["run.dir=unused", *TINY])
    named = apply_overrides(
        config,
        [
            *CORRIDOR[:2],
            "intent.wish={_target_: torchrl_fusion.feedback.EpisodeScoreWish, score_fn: "
            "test_user_env.steps_on_the_left, name: stay_left, targets: {adherence: {left_percent: {gap: 0.5}}, "
            "score_ratio: 0.9}}",
        ],
    )
    assert wish_name(named) == "stay_left" and wish_label(named) == "wish 'stay_left'"
    assert wish_targets(named) == {"adherence": {"left_percent": {"gap": 0.5}}, "score_ratio": 0.9}
    assert make_wish(named).episode_scores(
        TensorDict({"next": {"left_half": torch.tensor([[[True], [False], [True]]])}}, [1, 3])
    ).tolist() == [2.0]  # name and targets describe the wish; they are not arguments of EpisodeScoreWish
    unnamed = apply_overrides(config, CORRIDOR)
    assert wish_label(unnamed) == "custom wish (judged as preference)"
    # No stated target: the printed verdict judges the wish's own score; the reproduction's tables give none.
    assert wish_targets(unnamed)["adherence"] == {"wish_score": {"gap": 0.9}}
    assert wish_targets(unnamed, default=False) is None
    evaluated = {
        "results": {"dqn": {}, "dynamic": {}},
        "per_seed": {
            "dqn": [{"score": 1.0, "wish_score": 1.0, "left_percent": 0.0}] * 3,
            "dynamic": [{"score": 1.0, "wish_score": w, "left_percent": 0.0} for w in (3.0, 3.5, 4.0)],
        },
    }
    assert target_verdict(unnamed, evaluated) is None
    block = verdict_block(unnamed, evaluated)
    assert any(line.startswith("dynamic follows the wish: wish score more than DQN by 2.500") for line in block)
    assert block[-1].startswith("target for the wish (preference): open — retention 1.000")


@pytest.fixture(scope="module")
def corridor_task(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("corridor")
    config = _config(run_dir)
    train_task(config)
    return config


def test_the_dqn_is_evaluated_alone_before_any_intent_model_exists(corridor_task, capsys):
    config = apply_overrides(corridor_task, ["evaluate.methods=[dqn]", "evaluate.seeds=2"])
    run_dir = Path(config["run"]["dir"])
    assert not (run_dir / "checkpoints" / "intent.pt").exists()
    result = evaluate(config)
    assert set(result["results"]) == {"dqn"} and result["fusion_sources"] == {}
    saved = json.loads((run_dir / "evaluation" / "results.json").read_text())
    assert set(saved["checkpoints"]) == {"task"}  # what it read: the task policy alone
    assert "Fusion: not used" in (run_dir / "evaluation" / "results.md").read_text()
    assert verdict_block(config, result)[0].startswith("dqn score ")


def test_intent_episodes_all_a_fraction_or_a_count_the_storage_cannot_give(corridor_task, tmp_path):
    from torchrl_fusion.data import TrajectoryStorage

    stored = len(TrajectoryStorage.load(f"{corridor_task['run']['dir']}/trajectories"))
    child = apply_overrides(
        corridor_task, [f"run.dir={tmp_path / 'all'}", f"run.inherit=[{corridor_task['run']['dir']}]"]
    )
    assert train_intent(apply_overrides(child, ["intent.episodes=all"]))["labelled_episodes"] == stored
    half = apply_overrides(child, [f"run.dir={tmp_path / 'half'}", "intent.episodes=0.5"])
    assert train_intent(half)["labelled_episodes"] == round(stored / 2)
    too_many = apply_overrides(child, [f"run.dir={tmp_path / 'many'}", f"intent.episodes={stored + 1}"])
    with pytest.raises(
        ConfigError,
        match=f"intent.episodes = {stored + 1} asks for {stored + 1} episodes but the "
        f"trajectory storage holds {stored}",
    ):
        train_intent(too_many)
    assert not (tmp_path / "many" / "config_intent.yaml").exists()  # refused before anything was written
    for bad in ("0", "1.5", "some"):
        with pytest.raises(ConfigError, match="intent.episodes must be a count >= 1, 'all' or a fraction"):
            apply_overrides(child, [f"intent.episodes={bad}"])


def test_the_quickstart_honours_run_inherit(corridor_task, tmp_path, capsys):
    parent = corridor_task["run"]["dir"]
    child = apply_overrides(
        corridor_task, [f"run.dir={tmp_path / 'child'}", f"run.inherit=[{parent}]", "evaluate.methods=[dqn,dynamic]"]
    )
    summary = run_pipeline(child, log=lambda *_: None)
    assert summary["train_task"]["resumed"] and summary["train_task"]["from"] == str(parent)
    assert not (tmp_path / "child" / "checkpoints" / "task.pt").exists()
    assert not (tmp_path / "child" / "trajectories").exists()
    # Another task setting: the inherited policy does not match, so the child trains its own.
    other = apply_overrides(child, [f"run.dir={tmp_path / 'other'}", "task.lr=0.002", "evaluate.methods=[dqn]"])
    capsys.readouterr()
    trained = train_task(other)
    assert "from" not in trained and (tmp_path / "other" / "checkpoints" / "task.pt").exists()
    printed = capsys.readouterr().out
    assert "does not match this config (changed: ['task.lr'])" in printed
    # The stage ends with the greedy return and the frame it was measured at: what to check before going on.
    assert f"[train_task] greedy policy at frame {trained['frames']}: return {trained['eval_return']:.4g}" in printed


class Frames(EnvBase):
    """One uint8 image observation, called "pixels" as torchrl's GymWrapper calls it; two actions, 5 steps."""

    def __init__(self, batch_size):
        super().__init__(batch_size=torch.Size(batch_size))
        bs = self.batch_size
        self.observation_spec = Composite(
            pixels=Bounded(0, 255, (*bs, 3, 4, 4), dtype=torch.uint8),
            flag=Categorical(2, (*bs, 1), dtype=torch.bool),
            shape=bs,
        )
        self.action_spec = Categorical(2, shape=(*bs, 1))
        self.reward_spec = Unbounded((*bs, 1))

    def _reset(self, tensordict=None, **kwargs):
        return self.observation_spec.zero().update(self.full_done_spec.zero())

    def _step(self, tensordict):
        out = self.observation_spec.rand()
        out.update(self.full_done_spec.zero())
        out.set("reward", torch.ones(*self.batch_size, 1))
        return out

    def _set_seed(self, seed):
        pass


def make_frames(num_envs, seed):
    return Frames([num_envs])


def frames() -> EnvRegistration:
    return EnvRegistration(
        "frames",
        make_frames,
        signals=("flag",),
        metrics=[Metric("flag_percent", mean_signal_metric("flag", 100.0), True)],
    )


def test_the_only_observation_is_taken_and_an_integer_image_is_cast(capsys):
    config = apply_overrides(
        load_config("config", ["run.dir=unused"]), ["env.registration={_target_: test_own_environment.frames}"]
    )
    reg = registration(config).probe()
    assert reg.observation_key == "pixels" and reg.observation_dtype == torch.uint8
    assert "no 'observation' entry; the networks read the env's only observation, 'pixels'" in capsys.readouterr().out
    network = make_q_network(apply_overrides(config, ["task.hidden=[8]"]))
    values = network(torch.full((5, 3, 4, 4), 255, dtype=torch.uint8))
    assert values.shape == (5, 2) and values.dtype == torch.float32


def test_evaluate_prints_the_verdict_block(corridor_task, tmp_path, capsys):
    from omegaconf import OmegaConf

    child = apply_overrides(
        corridor_task,
        [
            f"run.dir={tmp_path / 'printed'}",
            f"run.inherit=[{corridor_task['run']['dir']}]",
            "evaluate.methods=[dqn,dynamic]",
        ],
    )
    train_intent(child)
    capsys.readouterr()
    run_stage(EVALUATE, OmegaConf.create(child))
    out = capsys.readouterr().out
    assert "Verdict on this run (95 % t-intervals over seeds):" in out
    assert "- dynamic keeps the task: retention" in out and "- target for the wish (preference):" in out
    assert "wish score" in out  # the custom wish has no adherence metric of its own: its score is the measure


def test_a_shared_machine_setting_threads_and_passive_openmp_waits():
    import subprocess
    import sys

    config = load_config("config", ["run.dir=unused"])
    with pytest.raises(ConfigError, match="run.threads must be > 0, got 0"):
        apply_overrides(config, ["run.threads=0"])
    assert apply_overrides(config, ["run.threads=1"])["run"]["threads"] == 1
    env = {k: v for k, v in __import__("os").environ.items() if k != "OMP_WAIT_POLICY"}
    probe = "import os, {first}; import torch; print(os.environ.get('OMP_WAIT_POLICY'))"
    ours_first = subprocess.run(
        [sys.executable, "-c", probe.format(first="torchrl_fusion")], env=env, capture_output=True, text=True
    )
    torch_first = subprocess.run(
        [sys.executable, "-c", "import torch; " + probe.format(first="torchrl_fusion")],
        env=env,
        capture_output=True,
        text=True,
    )
    assert ours_first.stdout.strip() == "PASSIVE"  # read when torch loads OpenMP: set before it
    assert torch_first.stdout.strip() == "None"  # too late to matter once torch is loaded: left alone
    kept = subprocess.run(
        [sys.executable, "-c", probe.format(first="torchrl_fusion")],
        env={**env, "OMP_WAIT_POLICY": "ACTIVE"},
        capture_output=True,
        text=True,
    )
    assert kept.stdout.strip() == "ACTIVE"


def test_the_acrobot_example_records_an_action_signal_and_judges_a_named_episode_wish(tmp_path, monkeypatch):
    from torchrl_fusion.data import TrajectoryStorage

    repo = Path(__file__).resolve().parents[1]
    monkeypatch.syspath_prepend(str(repo / "examples"))
    config = load_config(
        repo / "examples" / "acrobot_wish" / "configs" / "acrobot.yaml",
        [
            f"run.dir={tmp_path}",
            "env.registration.max_steps=30",
            "task.total_frames=800",
            "task.frames_per_batch=200",
            "task.learning_starts=200",
            "task.eval_every=5",
            "task.eval_episodes=4",
            "intent.updates=5",
            "evaluate.methods=[dqn,dynamic]",
            "evaluate.seeds=2",
            "evaluate.episodes=4",
            "evaluate.num_envs=4",
            "fusion.calibration.fitted_updates=60",  # the predicted front at a test's scale (3000 updates by default)
            "fusion.continuation_updates=60",  # the continuation values the front compares (intent_values: auto)
        ],
    )
    summary = run_pipeline(config, log=lambda *_: None)
    steps = TrajectoryStorage.load(tmp_path / "trajectories").buffer.storage[:200]
    # The signal of the action taken at each step, written beside the step's result.
    assert torch.equal(steps["next", "no_torque"].reshape(-1), steps["action"].reshape(-1) == 1)
    assert wish_label(config) == "wish 'idle'" and "idle percent" in summary["table"]
    assert any("above -30)" in line for line in summary["pattern"])  # the registration's floor for 30-step episodes


def test_the_cliffwalking_example_registers_its_one_hot_cell_and_edge_signal(monkeypatch):
    """The example's env passes torchrl's spec check, its observation is the one-hot cell and ``on_edge`` marks the
    cells right above the cliff (the DQN's shortest path: up, then ten steps along the edge)."""
    from torchrl.envs.utils import check_env_specs

    repo = Path(__file__).resolve().parents[1]
    monkeypatch.syspath_prepend(str(repo / "examples"))
    from cliffwalking_wish.registration import EDGE

    config = load_config(repo / "examples" / "cliffwalking_wish" / "configs" / "cliffwalking.yaml", ["run.dir=unused"])
    env = registration(config).make_env(2, 0)
    check_env_specs(env)
    td = env.reset()
    assert td["observation"].shape == (2, 48) and torch.equal(td["observation"].argmax(-1), torch.tensor([36, 36]))
    shortest = [0] + [1] * 11 + [2]  # up, right × 11, down (CliffWalking's actions: 0 up, 1 right, 2 down, 3 left)
    cells, edge = [], []
    for action in shortest:
        td = env.step(td.set("action", torch.full((2,), action)))["next"]
        cells.append(int(td["observation"][0].argmax()))
        edge.append(bool(td["on_edge"][0]))
    assert cells[-1] == 47 and sum(edge) == len([c for c in cells if c in EDGE]) == 10


def test_the_frozenlake_example_starts_in_the_top_left_quarter_and_marks_the_right_shore(monkeypatch):
    """The example's env passes torchrl's spec check, starts each episode on a frozen cell of the top-left quarter
    (seeded), reads the one-hot cell, and ``on_right_shore`` marks the rightmost column on the way to the goal."""
    from torchrl.envs import TransformedEnv
    from torchrl.envs.utils import check_env_specs

    repo = Path(__file__).resolve().parents[1]
    monkeypatch.syspath_prepend(str(repo / "examples"))
    from frozenlake_wish.registration import RIGHT_SHORE, _make_one

    from torchrl_fusion.envs import CellFeatures

    config = load_config(repo / "examples" / "frozenlake_wish" / "configs" / "frozenlake.yaml", ["run.dir=unused"])
    check_env_specs(registration(config).make_env(2, 0))
    starts = registration(config).make_env(4, 0).reset()["observation"].argmax(-1)
    assert all(cell // 8 < 4 and cell % 8 < 4 and cell != 19 for cell in starts.tolist())  # 19 = (2, 3), a hole
    assert torch.equal(registration(config).make_env(4, 0).reset()["observation"].argmax(-1), starts)  # seeded
    # From (0, 0): right along the top to the shore, then down it to the goal.
    env = TransformedEnv(_make_one(0, 100), CellFeatures(64, {"on_right_shore": RIGHT_SHORE}))
    td = env.reset()
    env.base_env._env.unwrapped.s = 0
    td["observation"] = torch.nn.functional.one_hot(torch.tensor(0), 64).float()
    shore, reward = [], 0.0
    for action in [2] * 7 + [1] * 7:  # FrozenLake's actions: 0 left, 1 down, 2 right, 3 up
        td = env.step(td.set("action", torch.tensor(action)))["next"]
        shore.append(bool(td["on_right_shore"]))
        reward += float(td["reward"])
    assert shore == [False] * 6 + [True] * 8 and reward == 1.0 and bool(td["terminated"])


def test_the_taxi_example_reads_the_one_hot_state_and_marks_the_middle_row(monkeypatch):
    """The example's env passes torchrl's spec check, starts in a seeded random state, reads the one-hot state, and
    ``in_middle_row`` marks exactly the states with the taxi in row 2 (Taxi's state: ((row · 5 + column) · 5 +
    passenger) · 4 + destination; action 0 moves south, 1 north)."""
    from torchrl.envs.utils import check_env_specs

    repo = Path(__file__).resolve().parents[1]
    monkeypatch.syspath_prepend(str(repo / "examples"))
    config = load_config(repo / "examples" / "taxi_wish" / "configs" / "taxi.yaml", ["run.dir=unused"])
    check_env_specs(registration(config).make_env(2, 0))
    env = registration(config).make_env(2, 0)
    td = env.reset()
    assert td["observation"].shape == (2, 500)
    assert torch.equal(registration(config).make_env(2, 0).reset()["observation"], td["observation"])  # seeded
    for action in [0, 0, 0, 0, 1, 1, 1, 1]:  # south to the wall, then north to it
        td = env.step(td.set("action", torch.full((2,), action)))["next"]
        state = td["observation"].argmax(-1)
        assert torch.equal(td["in_middle_row"].squeeze(-1), state // 100 == 2)
    assert (td["observation"].argmax(-1) // 100 == 0).all()  # four steps north from the bottom: the top row
