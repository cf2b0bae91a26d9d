"""Demo: dynamic policy fusion on a corridor, next to the DQN, RUDDER and static-fusion baselines.

A stand-in for the quickstart pipeline until the learned models exist. The agent walks a corridor of
8 cells to the goal at the right end (+1 there). The *task* action values are exact (value iteration
with γ = 0.9). The *intent* action values are hand-made, not learned: the user wants the agent to
linger at a checkpoint cell, so Q'(s, a) = exp(−|cell after a − checkpoint|), highest for the action
that leads to (or keeps it in) the checkpoint. Every method is one configuration of the same ``FusedActor``:

- ``dqn``:     fusion="task"             — walks straight to the goal, passing the checkpoint once;
- ``rudder``:  fusion="intent"           — reaches the checkpoint and never leaves it;
- ``static``:  T_ψ fixed (T_max/2, T_min) — either ignores the checkpoint or gets stuck;
- ``dynamic``: T_ψ from DynamicTemperature — lingers while g < η, then the task policy takes over.

Run:  python recipes/demo_fused_rollout.py [--eta 4 --t-min 0.05 --t-max 5 --t-task 0.05]
"""

from __future__ import annotations

import argparse

import torch
from torchrl.collectors import Collector
from torchrl.envs import TransformedEnv
from torchrl.envs.utils import ExplorationType

from torchrl_fusion.modules import FusedActor
from torchrl_fusion.testing import LineWorldEnv, corridor_action_values, tabular_q_module
from torchrl_fusion.transforms import DynamicTemperature

LENGTH, CHECKPOINT, GAMMA, MAX_STEPS = 8, 3, 0.9, 20


def make_actor(method: str, args) -> FusedActor:
    task, intent = corridor_action_values(LENGTH, CHECKPOINT, GAMMA)
    configs = {
        "dqn": dict(fusion="task", intent_temperature=args.t_min),
        "rudder": dict(fusion="intent", intent_temperature=args.t_min),
        "static (T_max/2)": dict(intent_temperature=args.t_max / 2),
        "static (T_min)": dict(intent_temperature=args.t_min),
        "dynamic": dict(),
    }
    return FusedActor(
        tabular_q_module(task, "action_value"),
        tabular_q_module(intent, "intent_action_value"),
        task_temperature=args.t_task,
        **configs[method],
    )


def make_env(args, batch_size=()):
    return TransformedEnv(
        LineWorldEnv(length=LENGTH, start=0, max_steps=MAX_STEPS, batch_size=batch_size),
        DynamicTemperature(t_min=args.t_min, t_max=args.t_max, eta=args.eta),
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--t-task", type=float, default=0.05, help="T_φ, the task policy's temperature")
    parser.add_argument("--t-min", type=float, default=0.05, help="T_min")
    parser.add_argument("--t-max", type=float, default=5.0, help="T_max")
    parser.add_argument("--eta", type=float, default=4.0, help="η, the accumulated-reward threshold")
    args = parser.parse_args()
    print(f"corridor of {LENGTH} cells, goal at {LENGTH - 1}, checkpoint at {CHECKPOINT}, {MAX_STEPS}-step limit")
    print(f"T_φ={args.t_task}  T_min={args.t_min}  T_max={args.t_max}  η={args.eta}\n")

    print(f"{'method':<18} {'checkpoint visits':>17} {'reached goal':>12} {'steps':>5}")
    for method in ["dqn", "rudder", "static (T_max/2)", "static (T_min)", "dynamic"]:
        with torch.no_grad():
            episode = make_env(args).rollout(MAX_STEPS, make_actor(method, args))
        visits = int((episode["next", "position"] == CHECKPOINT).sum())
        reached = bool(episode["next", "terminated"].any())
        print(f"{method:<18} {visits:>17} {str(reached):>12} {episode.shape[0]:>5}")
        if method == "dynamic":
            dynamic_episode = episode

    print("\ndynamic fusion, step by step:")
    print(f"{'t':>3} {'cell':>4} {'action':>6} {'g':>7} {'T_ψ next':>8}")
    names = ["left", "stay", "right"]
    for t in range(dynamic_episode.shape[0]):
        print(
            f"{t:>3} {dynamic_episode['position'][t].item():>4} {names[dynamic_episode['action'][t].item()]:>6} "
            f"{dynamic_episode['next', 'accumulated_intent_reward'][t].item():>7.3f} "
            f"{dynamic_episode['next', 'intent_temperature'][t].item():>8.3f}"
        )

    # The same actor inside a torchrl Collector over 4 sub-environments, evaluated greedily.
    collector = Collector(
        lambda: make_env(args, batch_size=[4]),
        make_actor("dynamic", args),
        frames_per_batch=4 * 40,
        total_frames=4 * 40,
        exploration_type=ExplorationType.DETERMINISTIC,
        auto_register_policy_transforms=False,  # this actor carries no recurrent state: no InitTracker needed
    )
    for batch in collector:
        episodes = int(batch["next", "done"].sum())
        goals = int(batch["next", "terminated"].sum())
        print(
            f"\nCollector: {batch.numel()} frames over 4 sub-environments, {episodes} episodes ended, {goals} at the goal"
        )
    collector.shutdown()


if __name__ == "__main__":
    main()
