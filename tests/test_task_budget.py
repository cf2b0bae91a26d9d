"""The task-advantage budget: the performance-difference lemma as a per-episode constraint of the fused policy.

On the corridor the task's Q is exact (γ^d, the goal at the end) and the hand-made intent wants to linger at a
checkpoint cell. The lemma, ``V(s_0) − V^π(s_0) = Σ_t γ^t c_t`` with ``c_t`` the forgone task advantage, bounds what
a budgeted fused policy loses: its discounted return is at least ``retention · V(s_0)``.
"""

import math

import pytest
import torch
from tensordict import TensorDict
from torchrl.collectors import Collector
from torchrl.envs import Compose, TransformedEnv
from torchrl.envs.utils import ExplorationType, check_env_specs

from torchrl_fusion.modules import FusedActor, FusionKeys, TaskAdvantageBudget
from torchrl_fusion.testing import LineWorldEnv, corridor_action_values, tabular_q_module
from torchrl_fusion.transforms import DynamicTemperature, TaskBudgetTracker

LENGTH, CHECKPOINT, GAMMA, MAX_STEPS = 8, 3, 0.9, 60


def make_env(start=0, batch_size=(), max_steps=MAX_STEPS):
    env = LineWorldEnv(length=LENGTH, start=start, max_steps=max_steps, batch_size=batch_size)
    return TransformedEnv(env, Compose(DynamicTemperature(t_min=0.05, t_max=5.0, eta=4.0), TaskBudgetTracker()))


def make_actor(retention=None, **kwargs):
    task, intent = corridor_action_values(LENGTH, CHECKPOINT, GAMMA)
    budget = None if retention is None else TaskAdvantageBudget(retention, **kwargs)
    return FusedActor(
        tabular_q_module(task, "action_value"),
        tabular_q_module(intent, "intent_action_value"),
        task_temperature=0.05,
        intent_temperature=0.05,  # static fusion at T_min: the intent wins wherever it may
        budget=budget,
    )


def discounted_return(episode):
    reward = episode["next", "reward"].reshape(-1)
    return float((reward * GAMMA ** torch.arange(reward.numel())).sum())


@pytest.mark.parametrize("retention", [0.5, 0.8, 0.95])
def test_the_return_keeps_the_budgeted_share_of_the_task_value(retention):
    start_value = GAMMA ** (LENGTH - 2)  # V(s_0) from cell 0: reward 1 on the 7th step
    with torch.no_grad():
        unbudgeted = make_env().rollout(MAX_STEPS, make_actor())
        episode = make_env().rollout(MAX_STEPS, make_actor(retention))
    assert not unbudgeted["next", "terminated"].any()  # without a budget the intent lingers for ever
    assert episode["next", "terminated"].any()
    assert discounted_return(episode) >= retention * start_value - 1e-6
    spent = episode["action_value"].amax(-1) - episode["action_value"].gather(-1, episode["action"][:, None])[:, 0]
    assert float(spent.sum()) <= (1 - retention) * start_value + 1e-6
    if retention <= 0.8:  # not the task alone: the intent had its way while the budget lasted
        assert episode.shape[0] > LENGTH - 1 and (episode["next", "position"] == CHECKPOINT).sum() > 1


def test_a_full_retention_is_the_task_policy_and_the_budget_is_carried_step_to_step():
    with torch.no_grad():
        episode = make_env().rollout(MAX_STEPS, make_actor(1.0))
        spending = make_env().rollout(MAX_STEPS, make_actor(0.8))
    assert episode.shape[0] == LENGTH - 1 and (episode["action"] == 2).all()
    left = spending["task_budget"][:, 0]
    assert math.isnan(left[0]) and torch.isfinite(left[1:]).all()
    taken = spending["task_budget_after"].gather(-1, spending["action"][:, None])[:, 0]
    torch.testing.assert_close(spending["next", "task_budget"][:, 0], taken)
    assert (left[2:] <= left[1:-1] + 1e-7).all() and (taken >= 0).all()


def test_a_floor_raises_the_budget():
    start_value = GAMMA ** (LENGTH - 2)
    td = TensorDict({"observation": torch.eye(LENGTH)[:1]}, [1])
    actor = make_actor(0.5, floor=-1.0)
    with torch.no_grad():
        actor(td)
    budget = td["task_budget_after"].amax()
    torch.testing.assert_close(budget, torch.tensor(0.5 * (start_value + 1.0)))


def test_each_sub_environment_opens_its_own_budget_at_its_own_reset():
    """Sub-environments with different step limits reset at different times inside a collector; each new episode
    starts from a fresh budget (NaN, then opened), the others carry theirs on."""
    collector = Collector(
        lambda: make_env(start=[0, 2], batch_size=[2], max_steps=[5, 9]),
        make_actor(0.8),
        frames_per_batch=2 * 30,
        total_frames=2 * 30,
        exploration_type=ExplorationType.DETERMINISTIC,
    )
    batch = next(iter(collector))
    collector.shutdown()
    for row in range(2):
        steps = batch[row]
        first = torch.cat([torch.tensor([True]), steps["next", "done"][:-1, 0]])
        assert torch.isnan(steps["task_budget"][first, 0]).all()
        assert torch.isfinite(steps["task_budget"][~first, 0]).all()
        opened = steps["task_budget_after"][first].amax(-1)
        values = steps["action_value"][first].amax(-1)
        torch.testing.assert_close(opened, 0.2 * values)


def test_check_env_specs_and_steps_without_the_budget_leave_it_unchanged():
    env = make_env(batch_size=[3])
    check_env_specs(env)
    rollout = env.rollout(4)  # random actions: no budget module ran
    assert torch.isnan(rollout["next", "task_budget"]).all()


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="retention must lie in"):
        TaskAdvantageBudget(1.5)
    with pytest.raises(ValueError, match="retention must be a finite number"):
        TaskAdvantageBudget(float("nan"))
    with pytest.raises(ValueError, match="floor must be a finite number"):
        TaskAdvantageBudget(0.9, floor=float("-inf"))
    budget = TaskAdvantageBudget(0.9)
    bad = TensorDict({"action_value": torch.tensor([[1.0, float("nan"), 0.0]])}, [1])
    with pytest.raises(ValueError, match="task action values 'action_value' contains a non-finite value"):
        budget(bad)
    empty = TensorDict({"action_value": torch.zeros(1, 3), "action_mask": torch.zeros(1, 3, dtype=torch.bool)}, [1])
    with pytest.raises(ValueError, match="row without a legal action"):
        budget(empty)
    task, intent = corridor_action_values(LENGTH, CHECKPOINT, GAMMA)
    with pytest.raises(ValueError, match="budget's keys"):
        FusedActor(
            tabular_q_module(task, "action_value"),
            tabular_q_module(intent, "intent_action_value"),
            task_temperature=0.05,
            budget=TaskAdvantageBudget(0.9, keys=FusionKeys(action_value="q")),
        )


def test_the_budget_floor_is_explicit_zero_or_the_score_floor_valued_over_the_longest_stored_episode(tmp_path):
    from torchrl_fusion.data import TrajectoryStorage
    from torchrl_fusion.envs import GridNavigationEnv
    from torchrl_fusion.pipeline import load_config
    from torchrl_fusion.pipeline.config import ConfigError
    from torchrl_fusion.pipeline.task_budget import budget_floor_of

    storage = TrajectoryStorage(1_000, tmp_path / "run" / "trajectories")
    for seed, steps in ((0, 12), (1, 20)):
        storage.extend(GridNavigationEnv(start=None, target=(0, 9), seed=seed, max_steps=steps).rollout(steps))
    base = [f"run.dir={tmp_path / 'run'}", "fusion.budget=0.95", "task.gamma=0.9"]
    assert budget_floor_of(load_config("quickstart", base)) == (0.0, "no score floor")
    assert budget_floor_of(load_config("quickstart", [*base, "fusion.budget_floor=-3"])) == (-3.0, "explicit")
    wish = "intent.wish={checkpoint: 1.0, targets: {score_floor: -20, score_ratio: 0.95}}"
    longest = int(storage.episode_lengths.max())
    floor, source = budget_floor_of(load_config("quickstart", [*base, wish]))
    assert source == "stored episodes" and longest > 1
    assert floor == pytest.approx(-20 / longest * (1 - 0.9**longest) / (1 - 0.9))
    with pytest.raises(ConfigError, match="give fusion.budget_floor"):
        budget_floor_of(load_config("quickstart", [*base, wish, f"run.dir={tmp_path / 'empty'}"]))


@pytest.mark.parametrize(
    ("budget", "within", "density", "guarded"),
    [
        (None, False, 1.0, False),  # no budget asked for
        (0.9, True, 0.0, True),  # a number always guards
        ("auto", True, 1.0, False),  # a candidate is predicted within the retention budget: trust the prediction
        ("auto", False, 1.0, True),  # none is, and the task rewards every step: the budget keeps the retention
        ("auto", False, 0.06, False),  # none is, but the reward comes at the end alone (the grid): no budget
    ],
)
def test_when_auto_runs_under_the_budget(budget, within, density, guarded):
    from torchrl_fusion.pipeline.task_budget import guarded_by_budget

    assert guarded_by_budget({"fusion": {"budget": budget}}, within, density) is guarded


def test_the_reward_density_counts_valid_steps_only():
    from torchrl_fusion.pipeline.task_budget import reward_density

    episodes = TensorDict(
        {
            "next": {"reward": torch.tensor([[[1.0], [0.0], [0.0]], [[-1.0], [-1.0], [5.0]]])},
            "mask": torch.tensor([[True, True, False], [True, True, True]]),
        },
        [2, 3],
    )
    assert reward_density(episodes) == pytest.approx(4 / 5)


def test_a_calibrated_budget_and_its_floor_resolve_without_the_storage(tmp_path, monkeypatch):
    """``fusion.budget: auto``: the budget the calibration chose and the floor it valued from the stored episodes are
    read back from its payload, so a run published without its trajectory storage evaluates under them."""
    from torchrl_fusion.pipeline import calibration, load_config

    settings = {"t_task": 0.1, "t_min": 0.2, "t_max": 0.4, "eta": 0.0, "slope": 1.0}
    payload = {"settings": settings, "budget": 0.95, "budget_floor": {"value": -63.4, "source": "stored episodes"}}
    monkeypatch.setattr(calibration, "calibrate_run", lambda config: payload)
    config = load_config("quickstart", [f"run.dir={tmp_path / 'published'}"])  # no storage there
    resolved = calibration.resolve_fusion_settings(config)
    assert (resolved.budget, resolved.budget_floor) == (0.95, -63.4)
    assert resolved.sources["budget"].startswith("calibrated") and resolved.sources["budget_floor"] == "stored episodes"
    explicit = calibration.resolve_fusion_settings(
        load_config("quickstart", [f"run.dir={tmp_path}", "fusion.budget_floor=-1"])
    )
    assert explicit.budget_floor == -1.0 and explicit.sources["budget_floor"] == "explicit"
