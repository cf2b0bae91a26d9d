"""Why dynamic fusion keeps CartPole's cart further left than the DQN does: where the fused action differs from the
DQN's greedy one, which way it pushes, what the DQN then chooses, and where the cart is 20 steps later.

Run from the repository root, on a run of ``configs/cartpole.yaml`` (its checkpoints and calibration)::

    PYTHONPATH=examples python examples/cartpole_wish/diagnose.py runs/cartpole

Episodes on seeds 900.. (never the reported 100..): 32 greedy episodes per method (dqn, dynamic, static).
"""

from __future__ import annotations

import sys

import torch

from torchrl_fusion.pipeline import load_config
from torchrl_fusion.pipeline.actors import build_actor
from torchrl_fusion.pipeline.calibration import resolve_fusion_settings
from torchrl_fusion.pipeline.factories import greedy_episodes
from torchrl_fusion.pipeline.fusion_settings import FusionTransforms
from torchrl_fusion.pipeline.intent import load_intent_model
from torchrl_fusion.pipeline.task import load_task_actor

PUSH_RIGHT = 1
HORIZON = 20


def _steps(episodes) -> dict[str, torch.Tensor]:
    """Per step (but the last ``HORIZON`` of each episode): the action, the DQN's and the intent model's argmax, the
    cart position and its displacement ``HORIZON`` steps later."""
    rows = {"action": [], "dqn": [], "intent": [], "x": [], "moved": []}
    for episode in episodes:
        keep = episode.shape[0] - HORIZON
        if keep <= 0:
            continue
        x = episode["observation"][:, 0]
        rows["action"].append(episode["action"].reshape(-1)[:keep])
        rows["dqn"].append(episode["action_value"].argmax(-1)[:keep])
        rows["intent"].append(episode["intent_action_value"].argmax(-1)[:keep])
        rows["x"].append(x[:keep])
        rows["moved"].append(x[HORIZON:] - x[:keep])
    return {key: torch.cat(values) for key, values in rows.items()}


def main(run_dir: str) -> None:
    config = load_config("examples/cartpole_wish/configs/cartpole.yaml", [f"run.dir={run_dir}"])
    settings = resolve_fusion_settings(config)
    task, intent = load_task_actor(config), load_intent_model(config)
    for method in ("dqn", "dynamic", "static"):
        actor = build_actor(settings, method, task, intent)
        fusion = FusionTransforms.for_actor(settings, intent, method)
        steps = _steps(greedy_episodes(config, actor, episodes=32, seed=900, num_envs=8, fusion=fusion))
        overturned = steps["action"] != steps["dqn"]
        share = lambda mask: f"{100 * mask.float().mean():.1f} %"  # noqa: E731
        print(f"{method}: cart right on {share(steps['x'] > 0)} of {len(overturned)} steps")
        print(f"  intent model's argmax pushes right on {share(steps['intent'] == PUSH_RIGHT)}")
        print(f"  the DQN's own argmax pushes right on {share(steps['dqn'] == PUSH_RIGHT)}")
        if overturned.any():
            print(
                f"  fused action differs from the DQN's on {share(overturned)}, pushing right on "
                f"{share(steps['action'][overturned] == PUSH_RIGHT)}; cart moved {HORIZON} steps later: "
                f"{steps['moved'][overturned].mean():+.4f} there, {steps['moved'][~overturned].mean():+.4f} elsewhere"
            )


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "runs/cartpole")
