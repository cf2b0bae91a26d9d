"""The paper's headline behaviour on a case cheap enough to be exact: the corridor with a checkpoint wish.

The task Q is exact (the goal at the corridor's end), the intent Q' hand-made (linger at the checkpoint cell): DQN
ignores the wish, the intent-only policy (RUDDER) fails the task, static fusion at T_min is dominated by the user,
and dynamic fusion does both — it lingers at the checkpoint, then the task takes over and reaches the goal.
"""

import pytest
import torch
from torchrl.collectors import Collector
from torchrl.envs import TransformedEnv
from torchrl.envs.utils import ExplorationType

from torchrl_fusion.modules import FusedActor
from torchrl_fusion.testing import LineWorldEnv, corridor_action_values, tabular_q_module
from torchrl_fusion.transforms import DynamicTemperature

LENGTH, CHECKPOINT, MAX_STEPS = 8, 3, 20
T_TASK, T_MIN, T_MAX, ETA = 0.05, 0.05, 5.0, 4.0
METHODS = {
    "dqn": dict(fusion="task"),
    "rudder": dict(fusion="intent"),
    "static_t_min": dict(intent_temperature=T_MIN),
    "static_t_max_half": dict(intent_temperature=T_MAX / 2),
    "dynamic": dict(),
}


def make_env(start=0, batch_size=()):
    return TransformedEnv(
        LineWorldEnv(length=LENGTH, start=start, max_steps=MAX_STEPS, batch_size=batch_size),
        DynamicTemperature(t_min=T_MIN, t_max=T_MAX, eta=ETA),
    )


def make_actor(method):
    task, intent = corridor_action_values(LENGTH, CHECKPOINT)
    return FusedActor(
        tabular_q_module(task, "action_value"),
        tabular_q_module(intent, "intent_action_value"),
        task_temperature=T_TASK,
        **METHODS[method],
    )


def outcome(method, start=0):
    with torch.no_grad():
        episode = make_env(start).rollout(MAX_STEPS, make_actor(method))
    return {
        "checkpoint_steps": int((episode["next", "position"] == CHECKPOINT).sum()),
        "reached_goal": bool(episode["next", "terminated"].any()),
    }


def test_dynamic_fusion_follows_the_user_and_completes_the_task():
    results = {method: outcome(method) for method in METHODS}
    assert results["dqn"] == {"checkpoint_steps": 1, "reached_goal": True}  # passes the checkpoint once: no wish
    assert not results["rudder"]["reached_goal"]  # the wish alone never finishes the task
    assert not results["static_t_min"]["reached_goal"]  # static fusion at T_min: the user dominates
    assert results["static_t_min"]["checkpoint_steps"] > results["dynamic"]["checkpoint_steps"]
    assert results["static_t_max_half"] == results["dqn"]  # static at T_max/2: the task dominates, the wish is lost
    assert results["dynamic"]["reached_goal"]  # dynamic fusion does both:
    assert results["dynamic"]["checkpoint_steps"] >= 3 * results["dqn"]["checkpoint_steps"]


@pytest.mark.parametrize("start", [0, 1, 2])
def test_the_pattern_holds_from_every_start_before_the_checkpoint(start):
    dqn, dynamic, rudder = outcome("dqn", start), outcome("dynamic", start), outcome("rudder", start)
    assert dqn["reached_goal"] and dynamic["reached_goal"] and not rudder["reached_goal"]
    assert dynamic["checkpoint_steps"] > dqn["checkpoint_steps"]


def test_the_pattern_holds_in_a_collector_over_sub_environments_with_partial_resets():
    """Each sub-environment's g and T_ψ reset with its own episode: every episode, not only the first, lingers and
    then reaches the goal."""
    collector = Collector(
        lambda: make_env(start=[0, 1, 2, 0], batch_size=[4]),
        make_actor("dynamic"),
        frames_per_batch=4 * 60,
        total_frames=4 * 60,
        exploration_type=ExplorationType.DETERMINISTIC,
        auto_register_policy_transforms=False,
    )
    batch = next(iter(collector))
    collector.shutdown()
    done = batch["next", "done"].squeeze(-1)
    assert int(batch["next", "truncated"].sum()) == 0  # no episode hit the step limit
    for env in range(4):
        ends = done[env].nonzero().squeeze(-1).tolist()
        assert len(ends) >= 3
        starts = [0] + [end + 1 for end in ends[:-1]]
        for first, last in zip(starts, ends):
            cells = batch["next", "position"][env, first : last + 1]
            assert int((cells == CHECKPOINT).sum()) >= 3 and int(cells[-1]) == LENGTH - 1
