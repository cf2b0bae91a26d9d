import functools
import math

import pytest
import torch
from torchrl.collectors import Collector, MultiSyncCollector
from torchrl.envs import ParallelEnv, SerialEnv, TransformedEnv
from torchrl.envs.utils import ExplorationType, check_env_specs

from torchrl_fusion.modules import FusedActor, FusionKeys, SigmoidTemperatureSchedule
from torchrl_fusion.testing import LineWorldEnv, linear_q_module, tabular_q_module
from torchrl_fusion.transforms import DynamicTemperature

LENGTH = 6
T_MIN, T_MAX = 0.2, 3.0
# Two corridors whose episodes end at different times: the first is truncated after 4 steps,
# the second reaches the goal (task Q below pushes right) after 3.
ENV_A = functools.partial(LineWorldEnv, length=LENGTH, start=0, max_steps=4)
ENV_B = functools.partial(LineWorldEnv, length=LENGTH, start=2, max_steps=7)


def make_actor(**kwargs):
    # Task Q: moving right is worth most everywhere; intent Q': seeded noise, so g changes every step.
    table = torch.tensor([[0.0, 0.5, 1.0]]).expand(LENGTH, 3)
    kwargs.setdefault("task_temperature", 0.5)
    return FusedActor(
        tabular_q_module(table, "action_value"),
        linear_q_module(LENGTH, 3, "intent_action_value", seed=3, scale=2.0),
        **kwargs,
    )


def transformed(env):
    return TransformedEnv(env, DynamicTemperature(T_MIN, T_MAX))


def make_serial_env():
    return transformed(SerialEnv(2, [ENV_A, ENV_B]))


def make_parallel_env():
    return transformed(ParallelEnv(2, [ENV_A, ENV_B], mp_start_method="spawn"))


def trace(data):
    """(action, g, T_ψ) per step, the quantities Algorithm 1 tracks."""
    return {
        "action": data["action"],
        "g": data["next", "accumulated_intent_reward"],
        "temperature": data["next", "intent_temperature"],
        "done": data["next", "done"],
    }


def solo_trace(env_fn, steps):
    with torch.no_grad():
        return trace(transformed(env_fn()).rollout(steps, make_actor(), break_when_any_done=False))


def assert_trace_equal(got, expected):
    for key in expected:
        torch.testing.assert_close(got[key], expected[key], msg=lambda m: f"{key}: {m}")


def algorithm1_reference(env_fn, task_table, intent_fn, steps, t_phi, schedule):
    """Algorithm 1 written out step by step, with plain tensor ops, for one environment."""
    env = env_fn()
    td = env.reset()
    g, temperature, last_value = 0.0, schedule.initial, 0.0
    actions, gs, temperatures = [], [], []
    for _ in range(steps):
        obs, mask = td["observation"], td["action_mask"]
        q = task_table[td["position"].item()]
        q_prime = intent_fn(obs)
        neg_inf = torch.tensor(-math.inf)
        pi_phi = torch.softmax(torch.where(mask, q / t_phi, neg_inf), -1)
        pi_psi = torch.softmax(torch.where(mask, q_prime / temperature, neg_inf), -1)
        action = int(torch.where(mask, torch.sqrt(pi_phi * pi_psi), neg_inf).argmax())
        r = q_prime - last_value  # Eq. 1 for every candidate action
        r_shifted = r - r[mask].mean()  # Eq. 5', mean over legal actions
        g += float(r_shifted[action])
        temperature = float(schedule(torch.tensor(g)))
        last_value = float(q_prime[action])
        actions.append(action)
        gs.append(g)
        temperatures.append(temperature)
        td["action"] = torch.tensor(action)
        td = env.step(td)["next"]
        if td["done"].item():
            td = env.reset()
            g, temperature, last_value = 0.0, schedule.initial, 0.0
    return torch.tensor(actions), torch.tensor(gs), torch.tensor(temperatures)


def test_rollout_equals_algorithm1():
    steps = 15
    actor = make_actor()
    task_table = actor.module[0].module.weight.detach().T
    intent_linear = actor.module[1].module
    with torch.no_grad():
        actions, gs, temperatures = algorithm1_reference(
            ENV_A, task_table, intent_linear, steps, 0.5, SigmoidTemperatureSchedule(T_MIN, T_MAX)
        )
        got = transformed(ENV_A()).rollout(steps, actor, break_when_any_done=False)
    torch.testing.assert_close(got["action"], actions)
    torch.testing.assert_close(got["next", "accumulated_intent_reward"].squeeze(-1), gs)
    torch.testing.assert_close(got["next", "intent_temperature"].squeeze(-1), temperatures)


def test_reset_values_and_first_temperature():
    env = transformed(LineWorldEnv(length=LENGTH, batch_size=[3]))
    td = env.reset()
    assert (td["accumulated_intent_reward"] == 0).all()
    assert (td["last_intent_value"] == 0).all()
    torch.testing.assert_close(
        td["intent_temperature"], torch.full((3, 1), SigmoidTemperatureSchedule(T_MIN, T_MAX).initial)
    )


@pytest.mark.parametrize(
    "make_env",
    [
        lambda: transformed(LineWorldEnv(length=LENGTH)),
        lambda: transformed(LineWorldEnv(length=LENGTH, batch_size=[3], start=[0, 1, 2])),
        make_serial_env,
        lambda: SerialEnv(2, [lambda: transformed(ENV_A()), lambda: transformed(ENV_B())]),
    ],
    ids=["single", "batched", "serial-outer-transform", "serial-inner-transform"],
)
def test_check_env_specs(make_env):
    check_env_specs(make_env())


@pytest.mark.parametrize(
    "make_env",
    [make_serial_env, lambda: transformed(LineWorldEnv(length=LENGTH, batch_size=[2], start=[0, 2], max_steps=[4, 7]))],
    ids=["serial", "native-batched"],
)
def test_partial_resets_match_each_env_run_alone(make_env):
    steps = 14
    with torch.no_grad():
        rollout = make_env().rollout(steps, make_actor(), break_when_any_done=False)
    got = trace(rollout)
    # The two sub-environments end their episodes at different steps ...
    assert not torch.equal(got["done"][0], got["done"][1])
    # ... and each one's trace equals that of the same env run alone.
    for index, env_fn in enumerate([ENV_A, ENV_B]):
        assert_trace_equal({k: v[index] for k, v in got.items()}, solo_trace(env_fn, steps))
    # After a step that ended env i's episode, only env i starts again from g = 0, T_ψ = schedule(0).
    initial = SigmoidTemperatureSchedule(T_MIN, T_MAX).initial
    done = rollout["next", "done"].squeeze(-1)
    for t in range(steps - 1):
        for i in range(2):
            g_next_root = rollout["accumulated_intent_reward"][i, t + 1]
            if done[i, t]:
                assert g_next_root.item() == 0.0
                assert rollout["intent_temperature"][i, t + 1].item() == pytest.approx(initial)
            else:
                torch.testing.assert_close(g_next_root, rollout["next", "accumulated_intent_reward"][i, t])


def test_inside_a_collector():
    steps = 14
    collector = Collector(
        make_serial_env,
        make_actor(),
        frames_per_batch=2 * steps,
        total_frames=2 * steps,
        exploration_type=ExplorationType.DETERMINISTIC,
    )
    try:
        data = next(iter(collector))
    finally:
        collector.shutdown()
    assert data.batch_size == (2, steps)
    for index, env_fn in enumerate([ENV_A, ENV_B]):
        assert_trace_equal({k: v[index] for k, v in trace(data).items()}, solo_trace(env_fn, steps))


@pytest.mark.slow
def test_inside_a_multisync_collector_over_parallel_envs():
    steps = 10
    collector = MultiSyncCollector(
        [make_parallel_env, make_parallel_env],
        make_actor(),
        frames_per_batch=4 * steps,
        total_frames=4 * steps,
        exploration_type=ExplorationType.DETERMINISTIC,
        cat_results="stack",
    )
    try:
        data = next(iter(collector))
    finally:
        collector.shutdown()
    data = data.reshape(-1, steps)  # [workers * sub-envs, steps]
    assert data.shape[0] == 4
    expected = [solo_trace(ENV_A, steps), solo_trace(ENV_B, steps)]
    for row in range(4):
        assert_trace_equal({k: v[row] for k, v in trace(data).items()}, expected[row % 2])


def test_g_is_unchanged_without_the_fused_actor():
    env = transformed(LineWorldEnv(length=LENGTH, batch_size=[2]))
    rollout = env.rollout(5)  # random actions, no redistributed rewards
    assert (rollout["next", "accumulated_intent_reward"] == 0).all()


def test_custom_keys_are_shared_with_the_actor():
    keys = FusionKeys(intent_temperature="t_psi", accumulated_intent_reward="g")
    env = TransformedEnv(ENV_A(), DynamicTemperature(T_MIN, T_MAX, keys=keys))
    rollout = env.rollout(6, make_actor(keys=keys), break_when_any_done=False)
    assert "t_psi" in rollout.keys() and "g" in rollout["next"].keys()


def test_bad_settings():
    with pytest.raises(ValueError, match="t_min and t_max"):
        DynamicTemperature()
    with pytest.raises(ValueError, match=r"t_min=5.0 > t_max=1.0"):
        DynamicTemperature(5.0, 1.0)
    with pytest.raises(ValueError, match="either a schedule"):
        DynamicTemperature(1.0, 2.0, schedule=SigmoidTemperatureSchedule(1.0, 2.0))
    with pytest.raises(ValueError, match="initial"):
        DynamicTemperature(schedule=lambda g: g.exp())
    with pytest.raises(NotImplementedError, match="TransformedEnv"):
        DynamicTemperature(1.0, 2.0)(LineWorldEnv().reset())


@pytest.mark.parametrize("bad_action", [3, -1])
def test_an_action_out_of_range_is_named(bad_action):
    # The per-step pick of the taken action's reward leaves the range check to gather, then names the index.
    env = transformed(ENV_A())
    td = env.reset()
    td = make_actor()(td)
    td["action"] = torch.tensor(bad_action)
    with pytest.raises(ValueError, match=f"index {bad_action} is out of range for 3 actions"):
        env.step(td)
