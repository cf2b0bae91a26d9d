"""Stage 1 for a policy trained elsewhere: its weights and its episodes imported instead of training a DQN."""

from __future__ import annotations

import shutil
from pathlib import Path

import torch

from torchrl_fusion.interop import import_episodes, load_policy_weights, policy_sha256, read_minari, read_replay_buffer
from torchrl_fusion.pipeline.factories import greedy_episodes, make_qvalue_actor, registration

__all__ = ["greedy_evaluation", "import_task_policy", "read_episode_source", "IMPORTED_SCORES"]

IMPORTED_SCORES = "imported"
"""The score set that scores coming with imported episodes are kept under (a Minari ``infos["score"]``, a replay
buffer's ``"score"``)."""


def greedy_evaluation(config: dict, actor, episodes: int, seed: int) -> dict:
    """The greedy ``actor``'s mean return and episode length over ``episodes`` episodes of ``config``'s env."""
    found = greedy_episodes(config, actor, episodes=episodes, seed=seed, num_envs=config["env"]["num_envs"])
    returns = torch.tensor([episode.get(("next", "reward")).float().sum().item() for episode in found])
    return {"eval_return": float(returns.mean()), "eval_episode_length": sum(e.numel() for e in found) / len(found)}


def read_episode_source(source: dict):
    """The flat steps of ``task.episodes`` (a replay buffer's ``dumps`` directory or a local Minari dataset) and a
    name for them in messages."""
    if source["format"] == "replay_buffer":
        return read_replay_buffer(source["path"]), f"the replay buffer {source['path']}"
    root = source.get("path")
    return read_minari(source["dataset_id"], root), f"the Minari dataset {source['dataset_id']!r}"


def import_task_policy(config: dict, run) -> dict:
    """Publishes ``checkpoints/task.pt`` from ``task.policy`` and ``trajectories/`` from ``task.episodes``.

    The weights are loaded into the task ``QValueActor`` (``task.network`` / ``task.hidden``: the architecture),
    the episodes imported in the env's layout (:func:`~torchrl_fusion.interop.import_episodes`); the checkpoint
    records the policy's path and SHA-256 and where the episodes came from, and the greedy policy's return on the
    env is printed. Run again with the same policy and episodes, nothing is done; a run directory holding another
    task policy is refused (``task.resume=false`` starts it over).
    """
    task = config["task"]
    path = Path(task["policy"]).expanduser()
    digest = policy_sha256(path)
    if task["policy_sha256"] and digest != task["policy_sha256"].lower():
        raise ValueError(f"{path} has SHA-256 {digest}, not task.policy_sha256 = {task['policy_sha256']}.")
    imported = {"policy": str(path), "sha256": digest, "episodes": dict(task["episodes"])}
    checkpoint = run.checkpoint_path("task")
    if checkpoint.exists():
        state = run.load_checkpoint("task")
        if state.get("imported") == imported and (run.own_trajectories / "trajectories.json").exists():
            print(
                f"[train_task] {run.path} holds this imported policy ({digest[:12]}…) and its episodes; nothing to do."
            )
            return {**state.get("summary", {}), "resumed": True}
        held = state.get("imported", {}).get("policy", "a task DQN trained here")
        raise FileExistsError(
            f"{run.path} holds another task policy ({held}); use another run.dir, or task.resume=false to replace it."
        )
    run.save_config("task")
    actor = make_qvalue_actor(config)
    load_policy_weights(actor, path)
    steps, source = read_episode_source(task["episodes"])
    # Episodes without a checkpoint: an import killed before its end; the checkpoint is what completes it.
    shutil.rmtree(run.own_trajectories, ignore_errors=True)
    storage = import_episodes(
        steps, registration(config), run.own_trajectories, source=source, score_name=IMPORTED_SCORES
    )
    summary = greedy_evaluation(config, actor, task["eval_episodes"], seed=task["seed"] + 1000)
    summary.update({"frames": storage.num_steps, "stored_episodes": len(storage), "policy_sha256": digest})
    print(
        f"[train_task] imported {path} (SHA-256 {digest}) and {len(storage)} episodes ({storage.num_steps} steps) "
        f"from {source}; the greedy policy's return: {summary['eval_return']:.4g} over {task['eval_episodes']} "
        f"episodes (mean length {summary['eval_episode_length']:.1f})."
    )
    run.save_checkpoint(
        "task",
        {
            "actor": actor.state_dict(),
            "frames": storage.num_steps,
            "iteration": 0,
            "complete": True,
            "total_frames": task["total_frames"],
            "summary": summary,
            "imported": imported,
        },
    )
    return summary
