"""A user's own environment and wish, registered from this test module (not from torchrl_fusion), end to end; the
worked example in examples/ (CartPole, "keep the cart on the left") through every stage; an installed package."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, OneHot, Unbounded
from torchrl.envs import EnvBase
from torchrl.envs.utils import check_env_specs

from torchrl_fusion.envs import EnvRegistration, Metric, mean_signal_metric
from torchrl_fusion.pipeline import load_config, run_pipeline
from torchrl_fusion.pipeline.config import apply_overrides

REPO = Path(__file__).resolve().parents[1]
LENGTH, HORIZON = 7, 12


class Corridor(EnvBase):
    """A batched corridor of 7 cells with one-hot actions (left, right), as a plain GymEnv would have them: +1 on
    reaching the right end; the user's signals are ``left_half`` (a boolean) and ``position`` (a float)."""

    def __init__(self, batch_size, seed: int = 0):
        super().__init__(batch_size=torch.Size(batch_size))
        bs = self.batch_size
        self.observation_spec = Composite(
            observation=Bounded(0.0, 1.0, (*bs, 1)),
            position=Unbounded((*bs, 1)),
            left_half=Categorical(2, (*bs, 1), dtype=torch.bool),
            steps=Unbounded((*bs, 1), dtype=torch.long),
            shape=bs,
        )
        self.action_spec = OneHot(2, shape=(*bs, 2))
        self.reward_spec = Unbounded((*bs, 1))
        self.full_done_spec = Composite(
            {k: Categorical(2, (*bs, 1), dtype=torch.bool) for k in ("done", "terminated", "truncated")}, shape=bs
        )
        self._generator = torch.Generator().manual_seed(seed)

    def _out(self, position, steps, **extra):
        return TensorDict(
            {
                "observation": position / (LENGTH - 1),
                "position": position,
                "left_half": position < LENGTH // 2,
                "steps": steps,
                **extra,
            },
            batch_size=self.batch_size,
        )

    def _reset(self, tensordict=None, **kwargs):
        position = torch.randint(1, LENGTH - 1, (*self.batch_size, 1), generator=self._generator).float()
        done = torch.zeros((*self.batch_size, 1), dtype=torch.bool)
        return self._out(
            position,
            torch.zeros_like(position, dtype=torch.long),
            done=done,
            terminated=done.clone(),
            truncated=done.clone(),
        )

    def _step(self, tensordict: TensorDictBase):
        move = tensordict["action"].float().argmax(-1, keepdim=True) * 2 - 1
        position = (tensordict["position"] + move).clamp(0, LENGTH - 1)
        steps = tensordict["steps"] + 1
        terminated = position == LENGTH - 1
        truncated = (steps >= HORIZON) & ~terminated
        return self._out(
            position,
            steps,
            reward=terminated.float(),
            done=terminated | truncated,
            terminated=terminated,
            truncated=truncated,
        )

    def _set_seed(self, seed):
        self._generator.manual_seed(seed or 0)


def make_corridor(num_envs: int, seed: int) -> Corridor:
    return Corridor([num_envs], seed)


def steps_on_the_left(episodes, valid) -> torch.Tensor:
    """The user's own episode scoring function: steps left of the centre."""
    return (episodes["next", "left_half"].squeeze(-1) & valid).float().sum(-1)


def corridor() -> EnvRegistration:
    return EnvRegistration(
        "corridor",
        make_corridor,
        signals=("left_half", "position"),
        metrics=[
            Metric("left_percent", mean_signal_metric("left_half", 100.0), True),
            Metric("score", lambda ep: ep["next", "reward"].sum().item(), True),
        ],
    )


TINY = [
    "task.total_frames=800",
    "task.frames_per_batch=80",
    "task.learning_starts=100",
    "task.eval_every=5",
    "task.eval_episodes=4",
    "task.hidden=[32]",
    "intent.episodes=20",
    "intent.updates=10",
    "morl.updates=20",
    "evaluate.seeds=1",
    "evaluate.episodes=4",
    "evaluate.num_envs=4",
    "fusion.t_task=0.5",
    "fusion.t_min=0.5",
    "fusion.t_max=2.0",
    "fusion.calibration.fitted_updates=60",  # the predicted front at a test's scale
    "fusion.continuation_updates=60",  # the continuation values the front compares (intent_values: auto)
]


def test_a_users_env_and_wish_from_another_module_run_end_to_end(tmp_path):
    check_env_specs(make_corridor(3, 0))
    config = load_config("config", [f"run.dir={tmp_path}", *TINY])
    config = apply_overrides(
        config,
        [
            f"env.registration={{_target_: {__name__}.corridor}}",
            "env.num_envs=4",
            f"intent.wish={{_target_: torchrl_fusion.feedback.EpisodeScoreWish, score_fn: {__name__}.steps_on_the_left}}",
        ],
    )
    summary = run_pipeline(config, log=lambda *_: None)
    results = json.loads((tmp_path / "evaluation" / "results.json").read_text())["results"]
    assert set(results) == {"dqn", "rudder", "morl", "static", "dynamic"}
    # The custom wish states no target: its own score (wish_score) is recorded and judged.
    assert set(results["dynamic"]) == {"left_percent", "score", "wish_score"} and "left percent" in summary["table"]
    assert "wish score" in summary["table"] and any("wish score" in line for line in summary["pattern"])
    # The one-hot actions went through the DQN, the storage, the intent model and the fused actor.
    from torchrl_fusion.data import TrajectoryStorage

    stored = TrajectoryStorage.load(tmp_path / "trajectories")
    assert stored.buffer.storage[:4]["action"].shape == (4, 2)


def test_the_worked_example_runs_every_stage(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(REPO / "examples"))
    config = load_config(
        REPO / "examples" / "cartpole_wish" / "configs" / "cartpole.yaml",
        [
            f"run.dir={tmp_path}",
            "task.total_frames=1200",
            "task.frames_per_batch=200",
            "task.learning_starts=200",
            "task.eval_every=5",
            "task.eval_episodes=4",
            "env.registration.max_steps=40",
            "intent.episodes=20",
            "intent.updates=10",
            "morl.updates=20",
            "evaluate.seeds=1",
            "evaluate.episodes=8",
            "fusion.calibration.fitted_updates=60",  # the predicted front at a test's scale (3000 updates by default)
            "fusion.continuation_updates=60",  # the continuation values the front compares (intent_values: auto)
        ],
    )
    summary = run_pipeline(config, log=lambda *_: None)
    results = json.loads((tmp_path / "evaluation" / "results.json").read_text())["results"]
    assert set(results["dynamic"]) == {"right_percent", "score"}
    assert 0 <= results["dqn"]["right_percent"]["mean"] <= 100 and 0 < results["dqn"]["score"]["mean"] <= 40
    assert summary["env"] == "cartpole"


@pytest.mark.slow
def test_an_installed_package_runs_the_quickstart_from_another_directory(tmp_path):
    """`pip install .` (not editable): the configs ship inside the package, so the quickstart runs anywhere."""
    target = tmp_path / "site"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "--quiet",
            "--no-deps",
            "--no-build-isolation",
            "--target",
            str(target),
            str(REPO),
        ],
        check=True,
        timeout=300,
        capture_output=True,
    )
    work = tmp_path / "elsewhere"
    work.mkdir()
    env = {**os.environ, "PYTHONPATH": str(target)}
    where = subprocess.run(
        [sys.executable, "-c", "import torchrl_fusion; print(torchrl_fusion.__file__)"],
        cwd=work,
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    assert where.stdout.startswith(str(target)), where.stdout
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "torchrl_fusion",
            "quickstart",
            "run.dir=run",
            "task.total_frames=600",
            "task.learning_starts=100",
            "task.eval_every=5",
            "task.eval_episodes=2",
            "intent.episodes=10",
            "intent.updates=5",
            "morl.updates=10",
            "evaluate.seeds=1",
            "evaluate.episodes=2",
            "evaluate.methods=[dqn,dynamic]",
            "fusion.calibration.fitted_updates=60",
            "fusion.continuation_updates=60",  # the continuation values the front compares (intent_values: auto)
        ],
        cwd=work,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert "| dynamic |" in out.stdout and (work / "run" / "evaluation" / "results.md").exists()
