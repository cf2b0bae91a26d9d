"""Dynamic policy fusion for continuous actions: Gaussian fusion, sampled fusion, the continuous intent model, the
point-navigation env, and the fused actor inside rollouts and collectors."""

import functools
import json
import math

import pytest
import torch
from recipe_runs import refused, run_recipe
from tensordict import TensorDict
from tensordict.nn import NormalParamExtractor, TensorDictModule, TensorDictModuleBase
from torchrl.collectors import Collector, MultiSyncCollector
from torchrl.envs import Compose, InitTracker, SerialEnv, TransformedEnv
from torchrl.envs.utils import ExplorationType, check_env_specs, set_exploration_type
from torchrl.modules import set_recurrent_mode

from torchrl_fusion.calibration.continuous import calibrate_continuous_fusion, squashed_entropy_per_dim
from torchrl_fusion.data import TrajectoryStorage
from torchrl_fusion.envs import PointNavigationEnv
from torchrl_fusion.envs.registrations import GridCellOneHot
from torchrl_fusion.modules import (
    CandidateSampler,
    CandidateStateUpdate,
    ContinuousFusedActor,
    ContinuousIntentLSTM,
    GaussianPolicyFusion,
    IntentKeys,
    SampledPolicyFusion,
    SigmoidTemperatureSchedule,
    geometric_gaussian_fusion,
    squash_action,
)
from torchrl_fusion.objectives import RUDDERLoss
from torchrl_fusion.pipeline.morl import relabel_transitions
from torchrl_fusion.pipeline.sac import SACSettings, make_sac_actor, make_sac_qvalue, train_offline_sac, train_sac
from torchrl_fusion.transforms import DynamicTemperature

T_MIN, T_MAX = 0.2, 3.0


def _normal_log_density(u, loc, variance):
    return -0.5 * (u - loc) ** 2 / variance - 0.5 * math.log(2 * math.pi * variance)


# -- closed-form Gaussian fusion ------------------------------------------------------------------------------------
def test_gaussian_fusion_matches_a_hand_computation():
    # T_φσ_φ² = 2·1 = 2, T_ψσ_ψ² = 0.5·4 = 2: equal precisions 1/2, so the mean is the midpoint and the variance 2.
    loc, scale = geometric_gaussian_fusion(
        torch.tensor([0.0]), torch.tensor([1.0]), 2.0, torch.tensor([3.0]), torch.tensor([2.0]), 0.5
    )
    torch.testing.assert_close(loc, torch.tensor([1.5]))
    torch.testing.assert_close(scale, torch.tensor([math.sqrt(2.0)]))


@pytest.mark.parametrize("case", [(0.3, 0.7, 1.0, -1.2, 1.5, 0.4), (2.0, 0.2, 0.1, 2.5, 0.9, 3.0)])
def test_gaussian_fusion_matches_the_normalised_product_of_densities(case):
    mu_a, sd_a, t_a, mu_b, sd_b, t_b = case
    u = torch.linspace(-12, 12, 200_001, dtype=torch.float64)
    # sqrt(p^{1/T_a} · q^{1/T_b}), normalised numerically on the grid.
    log_density = 0.5 * (_normal_log_density(u, mu_a, sd_a**2) / t_a + _normal_log_density(u, mu_b, sd_b**2) / t_b)
    density = torch.exp(log_density - log_density.max())
    density = density / torch.trapezoid(density, u)
    mean = torch.trapezoid(u * density, u)
    variance = torch.trapezoid((u - mean) ** 2 * density, u)
    loc, scale = geometric_gaussian_fusion(
        torch.tensor([mu_a], dtype=torch.float64),
        torch.tensor([sd_a], dtype=torch.float64),
        t_a,
        torch.tensor([mu_b], dtype=torch.float64),
        torch.tensor([sd_b], dtype=torch.float64),
        t_b,
    )
    assert loc.item() == pytest.approx(mean.item(), abs=1e-6)
    assert scale.item() ** 2 == pytest.approx(variance.item(), rel=1e-5)


def test_gaussian_fusion_of_equal_policies_is_the_policy():  # Lemma 1 for Gaussians
    loc, scale = torch.randn(5, 3), torch.rand(5, 3) + 0.1
    fused_loc, fused_scale = geometric_gaussian_fusion(loc, scale, 1.0, loc, scale, 1.0)
    torch.testing.assert_close(fused_loc, loc)
    torch.testing.assert_close(fused_scale, scale)


def test_gaussian_policy_fusion_reads_a_dynamic_temperature_per_row():
    td = TensorDict(
        {
            "loc": torch.zeros(2, 1),
            "scale": torch.ones(2, 1),
            "intent_loc": torch.full((2, 1), 2.0),
            "intent_scale": torch.ones(2, 1),
            "intent_temperature": torch.tensor([[1.0], [1e-4]]),
        },
        [2],
    )
    out = GaussianPolicyFusion(1.0)(td)
    assert out["fused_loc"][0].item() == pytest.approx(1.0)
    assert out["fused_loc"][1].item() == pytest.approx(2.0, abs=1e-3)  # a cold intent dominates
    with pytest.raises(KeyError, match="intent_temperature"):
        GaussianPolicyFusion(1.0)(td.exclude("intent_temperature"))


def test_pre_tanh_fusion_keeps_actions_in_bounds():
    low, high = torch.tensor([-2.0, 0.0]), torch.tensor([3.0, 0.5])
    loc, scale = geometric_gaussian_fusion(
        torch.randn(1000, 2) * 50,
        torch.rand(1000, 2) * 10 + 1e-3,
        0.5,
        torch.randn(1000, 2) * 50,
        torch.ones(1000, 2),
        2.0,
    )
    actions = squash_action(loc + scale * torch.randn(1000, 2) * 10, low, high)
    assert bool(((actions >= low) & (actions <= high)).all())


# -- sampled fusion -----------------------------------------------------------------------------------------------
def _candidates(loc, scale, q_of_u, k, t_phi, t_psi, *, low=-1.0, high=1.0):
    spec_dim = loc.shape[-1]
    sampler = CandidateSampler(k, t_phi, action_dim=spec_dim)
    td = TensorDict({"loc": loc, "scale": scale, "last_intent_value": torch.zeros(*loc.shape[:-1], 1)}, loc.shape[:-1])
    sampler(td)
    td["intent_action_value"] = q_of_u(td["candidate_pre_tanh"])
    return SampledPolicyFusion(t_phi, intent_temperature=t_psi)(td)


def test_a_flat_intent_keeps_the_task_mode():
    loc, scale = torch.randn(64, 2), torch.rand(64, 2) + 0.2
    out = _candidates(loc, scale, lambda u: torch.zeros(u.shape[:-1]), 16, 1.0, 1.0)
    assert bool((out["candidate_index"] == 0).all())
    torch.testing.assert_close(out["action"], torch.tanh(loc))


def test_a_decisive_intent_picks_its_best_candidate():
    loc, scale = torch.zeros(64, 1), torch.ones(64, 1)
    out = _candidates(loc, scale, lambda u: 100.0 * u[..., 0], 16, 1.0, 0.01)
    best = out["candidate_pre_tanh"][..., 0].argmax(-1)
    torch.testing.assert_close(out["candidate_index"], best)
    assert bool((out["action"][..., 0] > 0).all())


def test_the_intent_policy_alone_never_takes_the_task_mode():
    td = TensorDict({"loc": torch.zeros(32, 1), "scale": torch.ones(32, 1)}, [32])
    CandidateSampler(8, 1.0, action_dim=1, proposal="uniform")(td)
    td["intent_action_value"] = -td["candidate_pre_tanh"][..., 0].abs()  # the task's mode (u = 0) is the best
    td["last_intent_value"] = torch.zeros(32, 1)
    out = SampledPolicyFusion(1.0, intent_temperature=0.1, fusion="intent")(td)
    assert bool((out["candidate_index"] > 0).all())
    best = td["intent_action_value"][..., 1:].argmax(-1) + 1
    torch.testing.assert_close(out["candidate_index"], best)


def test_resampling_follows_the_fused_density():
    # π_f(u) ∝ N(u; 0, 2T_φ) · exp(Q'(u) / (2T_ψ)) with Q'(u) = u: a Gaussian of mean 2T_φ/(2T_ψ) = 1 and variance
    # 2T_φ = 1. Self-normalised resampling is exact as K grows (its bias is O(1/K): 0.95 at K = 64), so K = 512 here.
    torch.manual_seed(0)
    t_phi, t_psi = 0.5, 0.5
    loc, scale = torch.zeros(20_000, 1), torch.ones(20_000, 1)
    with set_exploration_type(ExplorationType.RANDOM):
        out = _candidates(loc, scale, lambda u: u[..., 0], 512, t_phi, t_psi)
    chosen = out["candidate_pre_tanh"].gather(-2, out["candidate_index"].reshape(-1, 1, 1).expand(-1, 1, 1)).squeeze()
    assert bool((out["candidate_index"] > 0).all())  # the mode is not a draw
    expected_mean = (2 * t_phi) / (2 * t_psi)
    assert chosen.mean().item() == pytest.approx(expected_mean, abs=0.05)
    assert chosen.var().item() == pytest.approx(2 * t_phi, abs=0.08)


# -- the continuous intent model ------------------------------------------------------------------------------------
def make_env(max_steps=20, batch_size=(), **kwargs):
    return PointNavigationEnv(batch_size=batch_size, max_steps=max_steps, **kwargs)


def make_intent(spec, seed=0):
    torch.manual_seed(seed)
    return ContinuousIntentLSTM(num_features=4, action_dim=2, action_spec=spec, hidden_size=16, head_hidden=8)


def make_task(seed=1):
    torch.manual_seed(seed)
    net = torch.nn.Sequential(torch.nn.Linear(4, 16), torch.nn.Tanh(), torch.nn.Linear(16, 4), NormalParamExtractor())
    return TensorDictModule(net, ["observation"], ["loc", "scale"])


def transformed(base, intent):
    return TransformedEnv(
        base, Compose(InitTracker(), intent.make_tensordict_primer(), DynamicTemperature(T_MIN, T_MAX))
    )


def make_actor(intent, spec, **kwargs):
    kwargs.setdefault("task_temperature", 1.0)
    return ContinuousFusedActor(make_task(), intent, spec, num_candidates=8, **kwargs)


def test_step_mode_equals_sequence_mode():
    base = make_env()
    intent = make_intent(base.action_spec)
    env = transformed(base, intent)
    with torch.no_grad():
        rollout = env.rollout(12, make_actor(intent, base.action_spec), break_when_any_done=False)
        index = rollout["candidate_index"].reshape(-1, 1)
        step_values = rollout["intent_action_value"].gather(-1, index)
        with set_recurrent_mode(True):
            sequence = intent(rollout.select("observation", "action", "is_init").clone())
    torch.testing.assert_close(step_values, sequence["intent_value"], atol=1e-5, rtol=1e-5)


def test_rudder_loss_trains_the_continuous_intent_model():
    # Score = the mean first action coordinate: the model must read the action, not only the state.
    torch.manual_seed(0)
    intent = ContinuousIntentLSTM(num_features=3, action_dim=1, hidden_size=16, head_hidden=8)
    action = torch.rand(64, 6, 1) * 2 - 1
    batch = TensorDict(
        {
            "observation": torch.randn(64, 6, 3),
            "action": action,
            "score": action.mean(1, keepdim=True).expand(64, 6, 1),
        },
        [64, 6],
    )
    loss = RUDDERLoss(intent)
    optimizer = torch.optim.Adam(loss.parameters(), lr=1e-2)
    first = None
    for _ in range(150):
        value = sum(v for k, v in loss(batch).items() if k.startswith("loss_"))
        first = value.item() if first is None else first
        optimizer.zero_grad()
        value.backward()
        optimizer.step()
    assert value.item() < 0.2 * first


# -- the env and the fused actor in rollouts and collectors ---------------------------------------------------------
def test_point_navigation_env_specs_and_partial_resets():
    check_env_specs(make_env(batch_size=[3]))
    env = make_env(batch_size=[2], start_jitter=0.0)
    td = env.reset()
    td["action"] = torch.tensor([[0.0, 1.0], [1.0, 0.0]])
    td = env.step(td)["next"]
    moved = td["position"].clone()
    td["_reset"] = torch.tensor([[True], [False]])
    after = env.reset(td)
    torch.testing.assert_close(after["position"][0], torch.tensor([0.5, 0.5]))
    torch.testing.assert_close(after["position"][1], moved[1])


def test_point_navigation_reaches_the_target_and_records_the_regions():
    env = make_env(start_jitter=0.0)
    td = env.reset()
    visited, crossed, rewards = [], [], []
    for _ in range(9):
        td["action"] = torch.tensor([0.0, 1.0])
        td = env.step(td)
        visited.append(bool(td["next", "in_desired"]))
        crossed.append(bool(td["next", "in_undesired"]))
        rewards.append(td["next", "reward"].item())
        td = td["next"]
    assert bool(td["terminated"])
    assert sum(rewards) == pytest.approx(9.0 + 1.0 - 9 * 0.1, abs=1e-5)  # distance gained, +1 at the target, step costs
    assert not any(visited)  # the straight path runs beside the checkpoint ...
    assert crossed == [False] * 5 + [True] + [False] * 3  # ... and through the undesired row y in [6, 7)


def test_fused_actor_check_env_specs_and_rollout():
    base = make_env()
    intent = make_intent(base.action_spec)
    env = transformed(base, intent)
    check_env_specs(env)
    rollout = env.rollout(6, make_actor(intent, base.action_spec))
    low, high = base.action_spec.space.low, base.action_spec.space.high
    assert bool(((rollout["action"] >= low) & (rollout["action"] <= high)).all())


def g_trace_is_algorithm1(data):
    """Along each row: g resets to 0 (and T_ψ to schedule(0)) where a new episode starts, and otherwise
    g_{t+1} = g_t + r_t(a_k) − mean_k r_t(a_k), T_ψ = schedule(g)."""
    schedule = SigmoidTemperatureSchedule(T_MIN, T_MAX)
    rewards = data["redistributed_reward"]
    taken = rewards.gather(-1, data["candidate_index"].unsqueeze(-1))
    expected_next = data["accumulated_intent_reward"] + taken - rewards.mean(-1, keepdim=True)
    torch.testing.assert_close(data["next", "accumulated_intent_reward"], expected_next)
    torch.testing.assert_close(data["next", "intent_temperature"], schedule(expected_next))
    starts = data["is_init"].squeeze(-1)
    assert bool((data["accumulated_intent_reward"][starts] == 0).all())
    torch.testing.assert_close(
        data["intent_temperature"][starts], torch.full_like(data["intent_temperature"][starts], schedule.initial)
    )
    assert bool((data["intent_state"][starts] == 0).all())
    return int(starts.sum())


ENV_SHORT = functools.partial(make_env, max_steps=4)
ENV_LONG = functools.partial(make_env, max_steps=7)


def _serial_env():
    intent = make_intent(make_env().action_spec)
    return transformed(SerialEnv(2, [ENV_SHORT, ENV_LONG]), intent)


def test_inside_a_collector_with_partial_resets():
    spec = make_env().action_spec
    collector = Collector(
        _serial_env,
        make_actor(make_intent(spec), spec),
        frames_per_batch=2 * 14,
        total_frames=2 * 14,
        exploration_type=ExplorationType.RANDOM,
    )
    try:
        data = next(iter(collector))
    finally:
        collector.shutdown()
    assert data.batch_size == (2, 14)
    assert not torch.equal(data["next", "done"][0], data["next", "done"][1])  # the sub-envs end at different steps
    assert g_trace_is_algorithm1(data) >= 4


@pytest.mark.slow
def test_inside_a_multisync_collector():
    spec = make_env().action_spec
    collector = MultiSyncCollector(
        [_serial_env, _serial_env],
        make_actor(make_intent(spec), spec),
        frames_per_batch=4 * 10,
        total_frames=4 * 10,
        exploration_type=ExplorationType.DETERMINISTIC,
        cat_results="stack",
    )
    try:
        data = next(iter(collector))
    finally:
        collector.shutdown()
    data = data.reshape(-1, 10)
    assert data.shape[0] == 4
    assert g_trace_is_algorithm1(data) >= 4


# -- bad input ----------------------------------------------------------------------------------------------------
def test_bad_input_is_named():
    spec = make_env().action_spec
    intent = make_intent(spec)
    step = TensorDict({"observation": torch.rand(3, 4), "is_init": torch.ones(3, 1, dtype=torch.bool)}, [3])
    with pytest.raises(KeyError, match="candidate_actions"):
        intent(step.clone())
    with pytest.raises(ValueError, match="outside the action bounds"):
        intent(step.clone().set("candidate_actions", torch.full((3, 4, 2), 1.5)))
    with pytest.raises(ValueError, match="NaN or Inf"):
        intent(step.clone().set("candidate_actions", torch.full((3, 4, 2), float("nan"))))
    with set_recurrent_mode(True), pytest.raises(ValueError, match="NaN or Inf"):
        episode = TensorDict(
            {"observation": torch.rand(1, 5, 4), "action": torch.full((1, 5, 2), float("nan"))}, [1, 5]
        )
        intent(episode)
    sampler = CandidateSampler(4, 1.0, action_spec=spec)
    with pytest.raises(ValueError, match="scale .scale. must be > 0"):
        sampler(TensorDict({"loc": torch.zeros(3, 2), "scale": torch.zeros(3, 2)}, [3]))
    with pytest.raises(ValueError, match="task policy loc 'loc' contains a non-finite"):
        sampler(TensorDict({"loc": torch.full((3, 2), float("nan")), "scale": torch.ones(3, 2)}, [3]))
    with pytest.raises(ValueError, match="num_candidates"):
        CandidateSampler(1, 1.0, action_spec=spec)
    with pytest.raises(ValueError, match="temperature"):
        SampledPolicyFusion(0.0)
    with pytest.raises(ValueError, match="NaN or Inf action"):
        env = make_env()
        env.step(env.reset().set("action", torch.tensor([float("nan"), 0.0])))


# -- calibration from stored data, and SAC ---------------------------------------------------------------------------
class LinearIntent(TensorDictModuleBase):
    """``Q'(s, a) = weight · a_0``: an intent model with the step-mode interface and no state to speak of."""

    def __init__(self, weight: float) -> None:
        super().__init__()
        self.weight = weight
        self.keys = IntentKeys(observation="observation")
        self.in_keys = [self.keys.observation, self.keys.candidate_actions]
        self.out_keys = [self.keys.action_value, self.keys.state_candidates]

    def forward(self, tensordict):
        candidates = tensordict.get(self.keys.candidate_actions)
        tensordict.set(self.keys.action_value, self.weight * candidates[..., 0])
        tensordict.set(self.keys.state_candidates, torch.zeros(*candidates.shape[:-1], 1))
        return tensordict

    def update_module(self):
        return CandidateStateUpdate(keys=self.keys)


def _stored_episodes(count=24, steps=6):
    torch.manual_seed(0)
    action = torch.rand(count, steps, 1) * 2 - 1
    score = action[..., 0].mean(1)  # the wish: push right
    return TensorDict(
        {
            "observation": torch.randn(count, steps, 2),
            "action": action,
            "mask": torch.ones(count, steps, dtype=torch.bool),
            "score": score.reshape(-1, 1, 1).expand(count, steps, 1).clone(),
        },
        [count, steps],
    )


def _fixed_task(scale: float):
    class Task(torch.nn.Module):
        def forward(self, observation):
            shape = (*observation.shape[:-1], 1)
            return torch.zeros(shape), torch.full(shape, scale)

    return TensorDictModule(Task(), ["observation"], ["loc", "scale"])


def test_continuous_calibration_is_scale_free_in_the_intent_values():
    low, high = -torch.ones(1), torch.ones(1)
    episodes, task = _stored_episodes(), _fixed_task(0.3)
    one = calibrate_continuous_fusion(episodes, task, LinearIntent(1.0), low, high, task_temperature=2.0)
    ten = calibrate_continuous_fusion(episodes, task, LinearIntent(10.0), low, high, task_temperature=2.0)
    assert 0 < one.t_min <= one.t_max
    assert ten.t_min == pytest.approx(10 * one.t_min, rel=1e-6)
    assert ten.t_max == pytest.approx(10 * one.t_max, rel=1e-6)
    assert ten.slope == pytest.approx(one.slope / 10, rel=1e-6)
    assert one.eta == 0.0 and one.measured["g_auc"] > 0.9  # g orders the right-pushing episodes first
    with pytest.raises(ValueError, match="no candidate action ever has a higher intent value"):
        calibrate_continuous_fusion(episodes, task, LinearIntent(0.0), low, high, task_temperature=2.0)


def test_continuous_calibration_sets_the_task_temperature_half_way_to_uniform():
    low, high = -torch.ones(1), torch.ones(1)
    episodes = _stored_episodes()
    calibration = calibrate_continuous_fusion(episodes, _fixed_task(0.05), LinearIntent(1.0), low, high)
    noise = torch.randn(64, 144, 1, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    loc, scale = torch.zeros(144, 1, dtype=torch.float64), torch.full((144, 1), 0.05, dtype=torch.float64)
    own = squashed_entropy_per_dim(loc, scale, 1.0, noise)
    reached = squashed_entropy_per_dim(loc, scale, calibration.t_task, noise)
    assert calibration.t_task > 1.0
    assert reached == pytest.approx(own + 0.5 * (math.log(2.0) - own), abs=1e-4)


@pytest.mark.slow
def test_sac_stores_every_training_episode(tmp_path):
    spec = make_env().action_spec
    actor = make_sac_actor("observation", 4, spec, hidden=(16,))
    storage = TrajectoryStorage(2_000, tmp_path / "trajectories")
    settings = SACSettings(total_frames=400, init_random_frames=200, episodes_per_batch=4, batch_size=32, hidden=(16,))
    summary = train_sac(
        lambda: make_env(batch_size=[4]),
        actor,
        make_sac_qvalue("observation", 4, 2, (16,)),
        storage,
        settings,
        progress=False,
    )
    assert summary["frames"] == storage.num_steps >= 400
    episodes = storage.episodes(storage.episode_ids)
    lengths = episodes["mask"].sum(-1)
    done = episodes["next", "done"].squeeze(-1)
    assert bool(done[torch.arange(len(lengths)), lengths - 1].all())  # complete episodes only
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        action = actor(make_env().reset())["action"]
    assert bool(((action >= -1) & (action <= 1)).all())


def test_morl_relabels_the_stored_transitions_and_trains_sac_offline(tmp_path):
    storage = TrajectoryStorage(1_000, tmp_path / "trajectories")
    env = make_env(batch_size=[6], max_steps=5)  # 5 steps never reach the target 9 cells away: one episode per row
    torch.manual_seed(0)
    rollout = env.rollout(5, break_when_any_done=False)
    rollout.set("mask", torch.ones(rollout.batch_size, dtype=torch.bool))
    storage.extend(rollout)
    intent = ContinuousIntentLSTM(
        100,
        2,
        action_spec=env.action_spec,
        feature_extractor=GridCellOneHot(10),
        keys=IntentKeys(observation="position"),
    )
    steps = relabel_transitions(storage, intent, alpha=0.25)
    assert steps.shape == (30,)
    torch.testing.assert_close(
        steps["next", "reward"], 0.25 * steps["next", "env_reward"] + 0.75 * steps["next", "human_reward"]
    )
    assert steps["next", "human_reward"].abs().max().item() == pytest.approx(1.0)
    with pytest.raises(ValueError, match="alpha"):
        relabel_transitions(storage, intent, alpha=1.5)
    steps = steps.exclude("intent_value", "intent_value_lookahead", "mask", ("next", "intent_reward"))
    actor = make_sac_actor("observation", 4, env.action_spec, hidden=(16,))
    settings = SACSettings(batch_size=16, hidden=(16,))
    metrics = train_offline_sac(steps, actor, make_sac_qvalue("observation", 4, 2, (16,)), 30, settings, progress=False)
    assert all(math.isfinite(value) for value in metrics.values())


@pytest.mark.slow
def test_the_continuous_navigation_recipe_runs_end_to_end(monkeypatch, tmp_path, capsys):
    run_dir = tmp_path / "run"
    tiny = ["--seeds", "900", "--episodes", "4", "--frames", "500", "--intent-updates", "20", "--morl-updates", "20"]
    run_recipe(
        monkeypatch, "recipes/continuous_navigation.py", "--modes", "preference", "--run-dir", str(run_dir), *tiny
    )
    results = json.loads((run_dir / "results.json").read_text())["results"]
    assert [r["mode"] for r in results] == ["preference"]
    assert sorted(results[0]["per_seed"]) == ["dynamic", "morl", "rudder", "sac", "static"]
    assert (run_dir / "sac.pt").exists() and (run_dir / "trajectories" / "trajectories.json").exists()
    assert "dynamic: retention" in capsys.readouterr().out
    err = refused(
        monkeypatch, capsys, "recipes/continuous_navigation.py", "--morl-alpha", "2", "--run-dir", str(run_dir)
    )
    assert "--morl-alpha" in err
