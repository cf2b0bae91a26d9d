"""Stage 1: the task policy — DQN with torchrl, every complete episode written to the trajectory storage."""

from __future__ import annotations

import shutil
from dataclasses import dataclass

import torch
from tensordict.nn import TensorDictSequential
from torchrl.data import LazyTensorStorage, ReplayBuffer
from torchrl.envs.utils import ExplorationType
from torchrl.modules import EGreedyModule
from torchrl.objectives import DQNLoss, HardUpdate, ValueEstimators
from tqdm.auto import tqdm

from torchrl_fusion.data import TrajectoryStorage, resize_trajectories
from torchrl_fusion.pipeline.factories import (
    action_spec,
    make_collector,
    make_qvalue_actor,
    make_reward_shaping,
    registration,
)
from torchrl_fusion.pipeline.run import (
    RunDirectory,
    config_changes,
    load_state_dict_checked,
    locked_stage,
    seed_everything,
)
from torchrl_fusion.pipeline.task_import import greedy_evaluation, import_task_policy

__all__ = [
    "TaskProgress",
    "dqn_update_loop",
    "episode_returns",
    "load_task_actor",
    "make_dqn_loss",
    "resume_task",
    "train_task",
]


def episode_returns(episodes) -> torch.Tensor:
    """Undiscounted returns of the complete episodes of a flat batch (delimited by ("next", "done"))."""
    reward = episodes["next", "reward"].reshape(-1)
    done = episodes["next", "done"].reshape(-1)
    if not done.any():
        return torch.zeros(0)
    last = int(done.nonzero().max()) + 1
    episode = torch.cumsum(done[:last].long(), 0) - done[:last].long()
    return torch.zeros(int(done.sum())).index_add_(0, episode, reward[:last].float())


def make_dqn_loss(config: dict, actor, spec) -> DQNLoss:
    """Double DQN with a delayed (target) value network and a TD(0) target with ``task.gamma``."""
    loss = DQNLoss(actor, double_dqn=True, delay_value=True, action_space=spec)
    loss.make_value_estimator(ValueEstimators.TD0, gamma=config["task"]["gamma"])
    return loss


def dqn_update_loop(
    loss, optimizer, target_updater, replay: ReplayBuffer, updates: int, grad_clip: float | None
) -> float:
    """``updates`` DQN updates on batches from ``replay``; returns the mean loss."""
    total = 0.0
    for _ in range(updates):
        batch = replay.sample()
        value = loss(batch)["loss"]
        optimizer.zero_grad(set_to_none=True)
        value.backward()
        if grad_clip:
            torch.nn.utils.clip_grad_norm_(loss.parameters(), grad_clip)
        optimizer.step()
        target_updater.step()
        total += value.detach().item()
    return total / max(updates, 1)


def load_task_actor(config: dict, stage: str = "task"):
    """The trained greedy ``QValueActor`` of ``stage`` (``"task"`` or ``"morl"``)."""
    actor = make_qvalue_actor(config)
    load_state_dict_checked(actor, RunDirectory(config).load_trained(stage)["actor"], stage)
    return actor


def _compatible(saved: dict, current: dict, sections: dict) -> None:
    """Raises if the run directory's checkpoint came from a different config (ignoring the given keys)."""
    for section, ignored in sections.items():
        changed = config_changes(saved, current, section, ignored)
        if changed:
            raise ValueError(
                f"{current['run']['dir']} holds a run with a different {section!r} config (changed: {changed}); "
                f"use another run.dir, or {section}.resume=false to start over."
            )


# What a resumed or inherited task run may change: how it is run, not what it trains.
_RESUME_IGNORED = {"env": {"num_workers"}, "task": {"resume", "total_frames", "eval_every"}}


def _inherited_task(run: RunDirectory, config: dict) -> dict | None:
    """The summary of an inherited run's complete task policy when this run has none of its own and that one was
    trained with the same ``env`` and ``task`` settings, for at least ``task.total_frames``; else None (train)."""
    own = run.checkpoint_path("task").exists() or (run.own_trajectories / "trajectories.json").exists()
    path = None if own or not config["task"]["resume"] else run.find_checkpoint("task")
    if path is None:
        return None
    payload = run.load_checkpoint("task", with_config=True)
    state = payload["state"]
    changed = [
        f"{section}.{key}"
        for section, ignored in _RESUME_IGNORED.items()
        for key in config_changes(payload["config"], config, section, ignored)
    ]
    if changed or not state.get("complete") or state.get("total_frames", 0) < config["task"]["total_frames"]:
        why = f"changed: {changed}" if changed else f"{state.get('frames')} frames"
        print(
            f"[train_task] the inherited task policy {path} does not match this config ({why}); training this run's own."
        )
        return None
    print(f"[train_task] uses the inherited task policy {path} ({state['frames']} frames); nothing to do.")
    return {**state.get("summary", {}), "frames": state["frames"], "resumed": True, "from": str(path.parents[1])}


@dataclass
class TaskProgress:
    """Where a task run stands (:func:`resume_task`): its trajectory storage, the frames stored and the collection
    iteration; ``finished`` holds the summary when the run is complete and nothing is left to train."""

    storage: TrajectoryStorage
    frames: int = 0
    iteration: int = 0
    finished: dict | None = None


def resume_task(run: RunDirectory, config: dict, actor, loss, optimizer, target_updater) -> TaskProgress:
    """The task run in ``run.dir`` as a crash, a kill or a finished run left it, loaded into ``actor``, ``loss`` and
    ``optimizer``: the storage on disk is the source of truth (every completed episode, none twice; the stored steps
    are the frames done); an interrupted run's progress checkpoint restores the weights, the target network and the
    optimiser; a finished one asked for more frames continues from ``task.pt``'s weights with a fresh optimiser; a
    complete checkpoint without its storage is refused (its stored episodes are what the user scores)."""
    task = config["task"]
    checkpoint, progress_checkpoint = run.checkpoint_path("task"), run.checkpoint_path("task_progress")
    if not (run.own_trajectories / "trajectories.json").exists():
        if checkpoint.exists() and run.load_checkpoint("task").get("complete"):
            # Retraining would replace a trained policy and, worse, store other episodes than those it was trained on.
            raise FileNotFoundError(
                f"{checkpoint} is a complete task checkpoint but its trajectory storage ({run.own_trajectories}) is "
                f"missing: the stored episodes are what the user scores. Restore them (recipes/reproduce.py "
                f"reproduce.regenerate_trajectories=true for a committed results/ run), or retrain from scratch with "
                f"task.resume=false (which deletes the checkpoint)."
            )
        progress_checkpoint.unlink(missing_ok=True)  # progress without its trajectories cannot be resumed
        return TaskProgress(TrajectoryStorage(task["storage_steps"], run.own_trajectories))
    storage = TrajectoryStorage.load(run.own_trajectories, repair=True)  # this stage holds the run's task lock
    iteration = 0
    if checkpoint.exists():
        payload = run.load_checkpoint("task", with_config=True)
        _compatible(payload["config"], config, _RESUME_IGNORED)
        state = payload["state"]
        if state.get("complete") and state.get("total_frames", 0) >= task["total_frames"]:
            print(f"[train_task] {run.path} is already trained ({state['frames']} frames); nothing to do.")
            done = {"frames": state["frames"], "stored_episodes": len(storage), "resumed": True}
            return TaskProgress(storage, finished=done)
    if progress_checkpoint.exists():  # interrupted: weights, target network and optimiser as they were
        payload = run.load_checkpoint("task_progress", with_config=True)
        _compatible(payload["config"], config, _RESUME_IGNORED)
        state = payload["state"]
        load_state_dict_checked(actor, state["actor"], "task")
        loss.load_state_dict(state["loss"])
        optimizer.load_state_dict(state["optimizer"])
        iteration = state["iteration"]
    elif checkpoint.exists():  # finished, asked for more frames: the published weights, a fresh optimiser
        state = run.load_checkpoint("task")
        load_state_dict_checked(actor, state["actor"], "task")
        if "loss" in state:  # written before the progress checkpoint existed
            loss.load_state_dict(state["loss"])
            optimizer.load_state_dict(state["optimizer"])
        else:
            target_updater.init_()
        iteration = state.get("iteration", 0)
    if storage.max_steps < task["total_frames"]:  # a published (compact) storage, asked for more frames
        storage = resize_trajectories(run.own_trajectories, max(task["storage_steps"], task["total_frames"]))
    return TaskProgress(storage, storage.num_steps, iteration)


@locked_stage("task")
def train_task(config: dict) -> dict:
    """Trains the task DQN; writes ``checkpoints/task.pt``, ``trajectories/`` and ``logs/task``.

    Collection runs through a torchrl ``Collector`` that yields complete episodes only
    (``trajs_per_batch``), which go both to the DQN's replay buffer and to the trajectory storage —
    the data the user later scores. ε decays linearly over ``task.eps_anneal_frames`` frames.

    Resumable (``task.resume``, default true): a progress checkpoint, ``task_progress.pt`` (weights, target network,
    optimiser, iteration), is written every ``task.eval_every`` iterations; started again with the same command after a
    crash or a kill, the stage reloads it, reopens the trajectory storage (every completed episode is on disk, none is
    written twice; the stored steps are the frames done), refills the replay buffer from the stored steps and collects
    the remaining frames. At the end it writes the published checkpoint, ``task.pt`` (the actor's weights, the frames,
    the config and the env interface: what evaluation and the later stages read, a quarter of the progress
    checkpoint's size), and deletes the progress one. A finished run is not retrained; asked for more frames, it
    continues from ``task.pt``'s weights with a fresh optimiser and the target network synced to them.
    ``task.resume=false`` deletes the run's task checkpoints and trajectories and starts over.

    With ``task.policy`` (and ``task.episodes``) nothing is trained: a policy trained elsewhere and its episodes are
    imported (:func:`~torchrl_fusion.pipeline.task_import.import_task_policy`).
    """
    task = config["task"]
    seed_everything(task["seed"])
    run = RunDirectory(config)
    checkpoint, progress_checkpoint = run.checkpoint_path("task"), run.checkpoint_path("task_progress")
    if not task["resume"]:
        checkpoint.unlink(missing_ok=True)
        progress_checkpoint.unlink(missing_ok=True)
        shutil.rmtree(run.own_trajectories, ignore_errors=True)
    if task["policy"] is not None:  # a policy trained elsewhere: imported with its episodes, nothing trained
        return import_task_policy(config, run)
    inherited = _inherited_task(run, config)
    if inherited is not None:
        return inherited
    run.save_config("task")
    logger = run.logger("task")
    actor = make_qvalue_actor(config)
    explore = EGreedyModule(
        action_spec(config),
        eps_init=task["eps_init"],
        eps_end=task["eps_end"],
        annealing_num_steps=task["eps_anneal_frames"],
        action_mask_key=registration(config).action_mask_key,
    )
    policy = TensorDictSequential(actor, explore)
    loss = make_dqn_loss(config, actor, action_spec(config))
    optimizer = torch.optim.Adam(loss.parameters(), lr=task["lr"])
    target_updater = HardUpdate(loss, value_network_update_interval=task["target_update_interval"])
    # Own generator: sampling stays reproducible whatever else consumes the global RNG (collectors, evaluations).
    # Shaping (task.shaping) applies to sampled batches only; storage and logged returns keep the env reward.
    replay = ReplayBuffer(
        storage=LazyTensorStorage(task["buffer_size"]),
        batch_size=task["batch_size"],
        generator=torch.Generator().manual_seed(task["seed"]),
        transform=make_reward_shaping(config),
    )
    resumed = resume_task(run, config, actor, loss, optimizer, target_updater)
    if resumed.finished is not None:
        return resumed.finished
    storage, frames, iteration, summary = resumed.storage, resumed.frames, resumed.iteration, {}
    explore.step(frames)  # ε continues from the frames already collected
    if frames:  # the replay buffer refilled from the stored steps
        replay.extend(storage.buffer.storage[max(0, frames - task["buffer_size"]) : frames].clone())

    def save_progress() -> None:
        run.save_checkpoint(
            "task_progress",
            {
                "actor": actor.state_dict(),
                "loss": loss.state_dict(),
                "optimizer": optimizer.state_dict(),
                "frames": frames,
                "iteration": iteration,
            },
        )

    # With trajs_per_batch the collector holds back unfinished episodes, so a run ends a little short of
    # total_frames; a resumed run collects what its predecessor had left.
    remaining = task["total_frames"] - frames
    if remaining > 0:
        collector = make_collector(
            config,
            policy,
            num_envs=config["env"]["num_envs"],
            seed=task["seed"] + iteration,
            frames_per_batch=task["frames_per_batch"],
            total_frames=remaining,
            trajs_per_batch=task["episodes_per_batch"],
            traj_format="cat",
            exploration_type=ExplorationType.RANDOM,
        )
        progress = tqdm(total=task["total_frames"], initial=frames, desc="train_task", unit="frame", mininterval=2.0)
        last_greedy = {}
        try:
            for episodes in collector:
                iteration += 1
                episodes = episodes.exclude(("collector", "traj_ids"))
                storage.extend(episodes)
                replay.extend(episodes.reshape(-1))
                frames += episodes.numel()
                explore.step(episodes.numel())
                progress.update(episodes.numel())
                metrics = {"episode_return": float(episode_returns(episodes).mean()), "epsilon": float(explore.eps)}
                if len(replay) >= task["learning_starts"]:
                    updates = max(1, int(episodes.numel() * task["updates_per_frame"]))
                    metrics["loss"] = dqn_update_loop(
                        loss, optimizer, target_updater, replay, updates, task["grad_clip"]
                    )
                    collector.update_policy_weights_()  # workers act with the new weights (and ε)
                if iteration % task["eval_every"] == 0:
                    greedy = greedy_evaluation(config, actor, task["eval_episodes"], seed=task["seed"] + 1000)
                    metrics.update(greedy)
                    last_greedy = {"greedy_return": greedy["eval_return"], "at_frame": frames}
                    save_progress()
                for key, value in metrics.items():
                    logger.log_scalar(key, value, step=frames)
                # The greedy return is what evaluation will see; the ε-greedy training return can look fine while
                # the greedy policy never solves the task, so the bar always shows the latest greedy one.
                shown = {k: v for k, v in metrics.items() if k not in ("eval_return", "eval_episode_length")}
                progress.set_postfix({k: round(v, 3) for k, v in {**shown, **last_greedy}.items()}, refresh=False)
                summary = metrics
        finally:
            progress.close()
            collector.shutdown()
    summary.update(greedy_evaluation(config, actor, task["eval_episodes"], seed=task["seed"] + 1000))
    summary.update({"frames": frames, "stored_episodes": len(storage)})
    print(
        f"[train_task] greedy policy at frame {frames}: return {summary['eval_return']:.4g} over "
        f"{task['eval_episodes']} episodes (mean length {summary['eval_episode_length']:.1f})"
        + (f"; ε-greedy training return {summary['episode_return']:.4g}" if "episode_return" in summary else "")
        + f"; {len(storage)} episodes stored. Check it before training an intent model: evaluate.methods=[dqn]."
    )
    run.save_checkpoint(
        "task",
        {
            "actor": actor.state_dict(),
            "frames": frames,
            "iteration": iteration,
            "complete": True,
            "total_frames": task["total_frames"],
            "summary": summary,
        },
    )
    progress_checkpoint.unlink(missing_ok=True)
    return summary
