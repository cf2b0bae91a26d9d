"""Fusion overhead: the dynamic fused actor against the greedy DQN actor with the same Q-network."""

from __future__ import annotations

import dataclasses
import time

import torch
from tensordict import TensorDict
from torchrl.envs import TransformedEnv

from benchmarks.common import median_seconds
from torchrl_fusion.envs import make_highway_env
from torchrl_fusion.modules import VAE
from torchrl_fusion.pipeline import load_config
from torchrl_fusion.pipeline.actors import build_actor
from torchrl_fusion.pipeline.calibration import resolve_fusion_settings
from torchrl_fusion.pipeline.factories import make_intent_model, make_qvalue_actor, registration
from torchrl_fusion.pipeline.fusion_settings import FusionTransforms
from torchrl_fusion.transforms import DynamicTemperature, TaskBudgetTracker


def _inputs(config: dict, batch: int) -> TensorDict:
    """One step's inputs for ``batch`` sub-environments, shaped from the env registration's specs."""
    reg = registration(config)
    data = {
        "action_mask": torch.ones(batch, reg.num_actions, dtype=torch.bool),
        "intent_temperature": torch.ones(batch, 1),
        "accumulated_intent_reward": torch.zeros(batch, 1),
        "last_intent_value": torch.zeros(batch, 1),
        "intent_state": torch.zeros(batch, 64),
        "is_init": torch.zeros(batch, 1, dtype=torch.bool),
        reg.observation_key: torch.rand(batch, *reg.observation_shape),
    }
    return TensorDict(data, batch_size=[batch])


def per_step_overhead(batches=(1, 64, 1024), repeats=7) -> list[dict]:
    rows = []
    for setting, overrides in [
        ("grid pixels", ["env.registration.observation=pixels", "intent.features=vae"]),
        ("highway 26", ["env=highway"]),
    ]:
        # Untrained networks: the paper's fusion settings (nothing to calibrate from).
        config = load_config("config", [*overrides, "fusion.calibrate=false"])
        settings = resolve_fusion_settings(config)
        torch.manual_seed(0)
        greedy = make_qvalue_actor(config)
        intent = make_intent_model(config, VAE() if setting.startswith("grid") else None)
        fused = build_actor(settings, "dynamic", greedy, intent)
        # The same actor choosing within a task-advantage budget (fusion.budget), with the transform that carries it.
        budgeted = build_actor(dataclasses.replace(settings, budget=0.95), "dynamic", greedy, intent)
        transform = DynamicTemperature(settings.t_min, settings.t_max)
        tracker = TaskBudgetTracker()
        for batch in batches:
            td = _inputs(config, batch)

            def run_greedy():
                with torch.no_grad():
                    greedy(td.copy())

            def run_fused():
                with torch.no_grad():
                    out = fused(td.copy())
                    transform._step(out, out.empty())

            def run_budgeted():
                with torch.no_grad():
                    out = budgeted(td.copy())
                    next_td = transform._step(out, out.empty())
                    tracker._step(out, next_td)

            inner = 1 if batch >= 1024 else 10
            t_greedy = median_seconds(run_greedy, repeats=repeats, inner=inner)
            t_fused = median_seconds(run_fused, repeats=repeats, inner=inner)
            t_budgeted = median_seconds(run_budgeted, repeats=repeats, inner=inner)
            rows.append(
                {
                    "setting": setting,
                    "batch": batch,
                    "greedy_ms": 1e3 * t_greedy,
                    "fused_ms": 1e3 * t_fused,
                    "ratio": t_fused / t_greedy,
                    "fused_with_budget_ms": 1e3 * t_budgeted,
                    "budget_ms": 1e3 * (t_budgeted - t_fused),
                }
            )
    return rows


def highway_loop(steps: int = 150, repeats: int = 3) -> dict:
    """A full evaluation loop (env.step + policy) on Highway: the fused actor's loop against a random policy's.

    Both loops drive the same env, from the same seed, through the same pre-drawn random actions — the fused actor
    computes its action (and carries its state) and the drawn one is executed — so the env's cost, which depends on
    where the episode goes (a reset costs many steps), is the same in both and the ratio is the actor's cost. The
    loops alternate, ``repeats`` times each, and each keeps its fastest."""
    config = load_config("config", ["env=highway", "fusion.calibrate=false"])
    settings = resolve_fusion_settings(config)  # untrained networks: the paper's settings
    torch.manual_seed(0)
    intent = make_intent_model(config)
    actor = build_actor(settings, "dynamic", make_qvalue_actor(config), intent)
    actions = torch.randint(5, (steps + 5,), generator=torch.Generator().manual_seed(0))
    one_hot = actor.policy_fusion.action_space == "one_hot"

    def loop(policy) -> float:
        env = TransformedEnv(make_highway_env(seed=0), FusionTransforms.for_actor(settings, intent).build())
        td = env.reset()
        start = None
        with torch.no_grad():
            for step in range(steps + 5):
                if step == 5:  # after a warm-up
                    start = time.perf_counter()
                td = policy(td)
                action = actions[step]
                td.set("action", torch.nn.functional.one_hot(action, 5).bool() if one_hot else action)
                _, td = env.step_and_maybe_reset(td)
        elapsed = time.perf_counter() - start
        env.close()
        return steps / elapsed

    best = {"random": 0.0, "fused": 0.0}
    for _ in range(repeats):
        best["random"] = max(best["random"], loop(lambda td: td))
        best["fused"] = max(best["fused"], loop(actor))
    random_sps, fused_sps = best["random"], best["fused"]
    return {"random_steps_per_s": random_sps, "fused_steps_per_s": fused_sps, "ratio": fused_sps / random_sps}


def overhead_beyond_networks(batches=(1, 1024), repeats=15) -> list[dict]:
    """What the fused actor costs beyond its two networks' forward passes (the task Q-network and the intent model's
    step), on Highway's 26 values: ``full − task network − intent model`` per step. The three are timed in turn
    within each repeat and each keeps its fastest repeat, so that another job's burst on the machine cannot land on
    one of them only; ``torch`` on one thread, as the evaluation's collectors run."""
    config = load_config("config", ["env=highway", "fusion.calibrate=false"])
    settings = resolve_fusion_settings(config)  # untrained networks: the paper's settings
    torch.manual_seed(0)
    actor = build_actor(settings, "dynamic", make_qvalue_actor(config), make_intent_model(config))
    task, intent = actor.module[0], actor.module[1]
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    rows = []
    try:
        for batch in batches:
            td = _inputs(config, batch)
            with_task = task(td.copy())
            calls = {
                "full": lambda: actor(td.copy()),
                "task": lambda: task(td.copy()),
                "intent": lambda: intent(with_task.copy()),
            }
            inner = 5 if batch >= 1024 else 200
            best = dict.fromkeys(calls, float("inf"))
            with torch.no_grad():
                for call in calls.values():  # warm-up
                    call()
                for _ in range(repeats):
                    for name, call in calls.items():
                        start = time.perf_counter()
                        for _ in range(inner):
                            call()
                        best[name] = min(best[name], (time.perf_counter() - start) / inner)
            networks = best["task"] + best["intent"]
            rows.append(
                {
                    "batch": batch,
                    "full_us": 1e6 * best["full"],
                    "networks_us": 1e6 * networks,
                    "overhead_us": 1e6 * (best["full"] - networks),
                    "overhead_share": (best["full"] - networks) / networks,
                }
            )
    finally:
        torch.set_num_threads(threads)
    return rows


if __name__ == "__main__":
    import argparse
    import json

    parser = argparse.ArgumentParser(description="one benchmark of this module, printed as JSON")
    parser.add_argument("what", nargs="?", default="beyond", choices=["beyond", "per_step"])
    what = parser.parse_args().what
    print(json.dumps(overhead_beyond_networks() if what == "beyond" else per_step_overhead(), indent=2))
