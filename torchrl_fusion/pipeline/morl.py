"""Stage 4: the MORL baseline — stored transitions relabelled with α·r_env + (1−α)·r_h, a new DQN trained offline."""

from __future__ import annotations

import torch
from torchrl.data import LazyTensorStorage, ReplayBuffer
from torchrl.objectives import HardUpdate
from tqdm.auto import tqdm

from torchrl_fusion.data import TrajectoryStorage
from torchrl_fusion.modules import RewardRedistribution
from torchrl_fusion.pipeline.config import user_labels_file
from torchrl_fusion.pipeline.factories import action_spec, make_qvalue_actor, make_reward_shaping
from torchrl_fusion.pipeline.intent import load_intent_model
from torchrl_fusion.pipeline.run import RunDirectory, locked_stage, seed_everything
from torchrl_fusion.pipeline.task import dqn_update_loop, make_dqn_loss

__all__ = ["relabel_transitions", "relabelled_transitions", "train_morl"]


def _checked_alpha(config: dict) -> float:
    alpha = config["morl"]["alpha"]
    if not 0.0 <= alpha <= 1.0:
        raise ValueError(f"morl.alpha must lie in [0, 1], got {alpha}.")
    return alpha


def relabelled_transitions(config: dict, storage: TrajectoryStorage, intent, chunk: int = 256):
    """All stored transitions relabelled with the config's ``morl.alpha`` (:func:`relabel_transitions`)."""
    return relabel_transitions(storage, intent, _checked_alpha(config), chunk)


@torch.no_grad()
def relabel_transitions(storage: TrajectoryStorage, intent, alpha: float, chunk: int = 256):
    """All stored transitions with ``("next", "reward") = α·r_env + (1−α)·r_h``.

    ``r_h`` is the intent model's redistributed reward (Eq. 1), divided by its largest magnitude over
    the storage so that it lies in ``[−1, 1]``; the environment reward is kept as ``("next", "env_reward")``.
    Works for any intent model with a sequence mode (:class:`~torchrl_fusion.modules.IntentLSTM`,
    :class:`~torchrl_fusion.modules.ContinuousIntentLSTM`).
    """
    if not 0.0 <= alpha <= 1.0:
        raise ValueError(f"alpha must lie in [0, 1], got {alpha}.")
    redistribution = RewardRedistribution(intent)
    parts = []
    ids = storage.episode_ids
    for start in range(0, len(ids), chunk):
        episodes = redistribution(storage.episodes(ids[start : start + chunk]))
        parts.append(episodes[episodes["mask"]])
    steps = torch.cat(parts)
    human = steps["next", "intent_reward"]
    scale = human.abs().max().clamp_min(1e-8)
    env_reward = steps["next", "reward"]
    steps.set(("next", "env_reward"), env_reward.clone())
    steps.set(("next", "human_reward"), human / scale)
    steps.set(("next", "reward"), alpha * env_reward + (1 - alpha) * human / scale)
    return steps


@locked_stage("morl")
def train_morl(config: dict) -> dict:
    """Trains the MORL DQN offline from the stored transitions (no environment step); writes ``checkpoints/morl.pt``."""
    morl = config["morl"]
    _checked_alpha(config)  # before any loading
    seed_everything(morl["seed"])
    run = RunDirectory(config)
    # Its rewards come from the intent model: with a user's labels file (which may have changed) it always trains.
    finished = None if user_labels_file(config["intent"]) else run.finished("morl", ("morl", "intent", "task"))
    if finished is not None:
        print(f"[train_morl] {finished['from']} already holds the MORL policy of this config; nothing to do.")
        return finished
    run.save_config("morl")
    storage = run.open_trajectories()
    steps = relabelled_transitions(config, storage, load_intent_model(config))
    steps = steps.exclude("intent_value", "intent_value_lookahead", "mask", ("next", "intent_reward"))
    # The task DQN's shaping, if any, on the α·r_env part.
    replay = ReplayBuffer(
        storage=LazyTensorStorage(steps.shape[0]),
        batch_size=morl["batch_size"],
        generator=torch.Generator().manual_seed(morl["seed"]),
        transform=make_reward_shaping(config, weight=_checked_alpha(config)),
    )
    replay.extend(steps)
    actor = make_qvalue_actor(config)
    loss = make_dqn_loss(config, actor, action_spec(config))
    optimizer = torch.optim.Adam(loss.parameters(), lr=morl["lr"])
    target = HardUpdate(loss, value_network_update_interval=config["task"]["target_update_interval"])
    logger = run.logger("morl")
    chunk = 100
    progress = tqdm(range(0, morl["updates"], chunk), desc="train_morl", mininterval=2.0)
    value = float("nan")
    for start in progress:
        value = dqn_update_loop(
            loss, optimizer, target, replay, min(chunk, morl["updates"] - start), config["task"]["grad_clip"]
        )
        logger.log_scalar("loss", value, step=start)
    summary = {"morl_loss": value, "transitions": int(steps.shape[0])}
    run.save_checkpoint("morl", {"actor": actor.state_dict(), "summary": summary})
    return summary
