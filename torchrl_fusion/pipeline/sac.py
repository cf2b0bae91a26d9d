"""The task policy for continuous actions: SAC with torchrl, every complete episode written to the trajectory storage.

The continuous counterpart of :mod:`torchrl_fusion.pipeline.task`'s DQN: torchrl's ``SACLoss`` on a
``ProbabilisticActor`` with a ``TanhNormal`` and two Q-networks, a ``Collector`` that yields complete episodes only,
which go both to the replay buffer and to the :class:`~torchrl_fusion.data.TrajectoryStorage` that the user scores.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import torch
from tensordict.nn import NormalParamExtractor, TensorDictModule
from torch import nn
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, ReplayBuffer, TensorSpec
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType
from torchrl.modules import MLP, ProbabilisticActor, TanhNormal, ValueOperator
from torchrl.objectives import SACLoss, SoftUpdate
from tqdm.auto import tqdm

from torchrl_fusion.data import TrajectoryStorage
from torchrl_fusion.modules.intent.continuous import action_bounds
from torchrl_fusion.pipeline.task import episode_returns

__all__ = [
    "SACSettings",
    "make_sac_actor",
    "make_sac_loss",
    "make_sac_qvalue",
    "sac_update_loop",
    "train_offline_sac",
    "train_sac",
]


@dataclass(frozen=True)
class SACSettings:
    """SAC's settings (torchrl's defaults where it has them; the sizes for small state vectors).

    Attributes:
        total_frames: env steps to collect. init_random_frames: of which the first are uniform random actions.
        episodes_per_batch: complete episodes per collector batch. updates_per_frame: gradient steps per frame.
        batch_size, buffer_size, lr, gamma: as usual. tau: the target Q-networks' soft update (``1 − eps``).
        hidden: the actor's and the Q-networks' hidden layers.
        alpha_init, fixed_alpha: SAC's entropy coefficient, its start (0.05: with torchrl's 1.0 the entropy bonus
            outweighed reaching the point-navigation target, measured on env seed 5) and whether it stays fixed.
    """

    total_frames: int = 10_000
    init_random_frames: int = 2_000
    episodes_per_batch: int = 8
    updates_per_frame: float = 1.0
    batch_size: int = 256
    buffer_size: int = 100_000
    lr: float = 3e-4
    gamma: float = 0.99
    tau: float = 0.005
    hidden: Sequence[int] = (64, 64)
    alpha_init: float = 0.05
    fixed_alpha: bool = False

    def __post_init__(self):
        for name in ("total_frames", "episodes_per_batch", "batch_size", "buffer_size"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"SACSettings.{name} must be >= 1, got {getattr(self, name)}.")
        if not (0.0 < self.tau <= 1.0 and 0.0 < self.gamma <= 1.0 and self.lr > 0 and self.updates_per_frame > 0):
            raise ValueError(f"SACSettings: need 0 < tau, gamma <= 1 and lr, updates_per_frame > 0; got {self}.")


def make_sac_actor(
    observation_key, observation_dim: int, action_spec: TensorSpec, hidden: Sequence[int] = (64, 64)
) -> ProbabilisticActor:
    """A tanh-Gaussian ``ProbabilisticActor``: its ``module[0]`` writes the pre-tanh ``"loc"`` and ``"scale"`` (what
    :class:`~torchrl_fusion.modules.ContinuousFusedActor` reads), the distribution squashes into the spec's bounds."""
    action_dim = int(action_spec.shape[-1])
    low, high = action_bounds(action_spec, action_dim)
    net = nn.Sequential(
        MLP(in_features=observation_dim, out_features=2 * action_dim, num_cells=list(hidden), activation_class=nn.ReLU),
        NormalParamExtractor(scale_mapping="biased_softplus_1.0", scale_lb=1e-4),
    )
    return ProbabilisticActor(
        TensorDictModule(net, in_keys=[observation_key], out_keys=["loc", "scale"]),
        in_keys=["loc", "scale"],
        spec=action_spec,
        distribution_class=TanhNormal,
        distribution_kwargs={"low": low, "high": high},
        default_interaction_type=ExplorationType.RANDOM,
    )


def make_sac_qvalue(observation_key, observation_dim: int, action_dim: int, hidden: Sequence[int] = (64, 64)):
    """``Q(s, a)``: an MLP on the observation and the action, as a torchrl ``ValueOperator``."""
    net = MLP(
        in_features=observation_dim + action_dim, out_features=1, num_cells=list(hidden), activation_class=nn.ReLU
    )
    return ValueOperator(net, in_keys=[observation_key, "action"])


def make_sac_loss(
    actor: ProbabilisticActor, qvalue: ValueOperator, settings: SACSettings
) -> tuple[SACLoss, SoftUpdate]:
    """torchrl's ``SACLoss`` (two Q-networks, TD(0) with ``settings.gamma``) and its soft target update."""
    loss = SACLoss(
        actor_network=actor,
        qvalue_network=qvalue,
        num_qvalue_nets=2,
        loss_function="l2",
        alpha_init=settings.alpha_init,
        fixed_alpha=settings.fixed_alpha,
    )
    loss.make_value_estimator(gamma=settings.gamma)
    return loss, SoftUpdate(loss, tau=settings.tau)


def sac_update_loop(loss: SACLoss, optimizer, target: SoftUpdate, replay: ReplayBuffer, updates: int) -> dict:
    """``updates`` SAC updates (actor, Q-networks and the entropy coefficient together) on batches from ``replay``;
    returns the mean of each loss and ``alpha``."""
    totals: dict[str, float] = {}
    for _ in range(updates):
        out = loss(replay.sample())
        value = out["loss_actor"] + out["loss_qvalue"] + out["loss_alpha"]
        optimizer.zero_grad(set_to_none=True)
        value.backward()
        optimizer.step()
        target.step()
        for key in ("loss_actor", "loss_qvalue", "loss_alpha", "alpha"):
            totals[key] = totals.get(key, 0.0) + float(out[key].detach()) / updates
    return totals


def train_offline_sac(
    transitions,
    actor: ProbabilisticActor,
    qvalue: ValueOperator,
    updates: int,
    settings: SACSettings = SACSettings(),
    *,
    seed: int = 0,
    progress: bool = True,
) -> dict:
    """SAC on a fixed set of stored transitions (``[N]``, e.g. relabelled ones), no environment step: the continuous
    counterpart of the MORL baseline's offline DQN. Returns the last chunk's mean losses."""
    torch.manual_seed(seed)
    loss, target = make_sac_loss(actor, qvalue, settings)
    optimizer = torch.optim.Adam(loss.parameters(), lr=settings.lr)
    replay = ReplayBuffer(
        storage=LazyTensorStorage(transitions.shape[0]),
        batch_size=settings.batch_size,
        generator=torch.Generator().manual_seed(seed),
    )
    replay.extend(transitions)
    metrics, chunk = {}, 100
    for start in tqdm(range(0, updates, chunk), desc="train_offline_sac", mininterval=2.0, disable=not progress):
        metrics = sac_update_loop(loss, optimizer, target, replay, min(chunk, updates - start))
    return metrics


def train_sac(
    make_env: Callable[[], EnvBase],
    actor: ProbabilisticActor,
    qvalue: ValueOperator,
    storage: TrajectoryStorage,
    settings: SACSettings = SACSettings(),
    *,
    seed: int = 0,
    logger=None,
    progress: bool = True,
) -> dict:
    """Trains ``actor`` with SAC on ``make_env()``'s env; every complete episode goes to ``storage``.

    ``seed`` seeds torch's generator before the loss is built: seed it before building ``actor`` and ``qvalue`` too
    (their initial weights), and the run is the same in every process.

    Returns the last training metrics (``episode_return``, the losses, ``alpha``) and ``frames``.
    """
    torch.manual_seed(seed)
    loss, target = make_sac_loss(actor, qvalue, settings)
    optimizer = torch.optim.Adam(loss.parameters(), lr=settings.lr)
    replay = ReplayBuffer(
        storage=LazyTensorStorage(settings.buffer_size),
        batch_size=settings.batch_size,
        generator=torch.Generator().manual_seed(seed),
    )
    env = make_env()
    env.set_seed(seed)
    collector = Collector(
        env,
        actor,
        frames_per_batch=settings.episodes_per_batch * 32,
        total_frames=settings.total_frames,
        init_random_frames=settings.init_random_frames,
        trajs_per_batch=settings.episodes_per_batch,
        traj_format="cat",
        exploration_type=ExplorationType.RANDOM,
    )
    bar = tqdm(total=settings.total_frames, desc="train_sac", unit="frame", mininterval=2.0, disable=not progress)
    frames, metrics = 0, {}
    try:
        for episodes in collector:
            episodes = episodes.exclude(("collector", "traj_ids"))
            storage.extend(episodes)
            replay.extend(episodes.reshape(-1))
            frames += episodes.numel()
            bar.update(episodes.numel())
            metrics = {"episode_return": float(episode_returns(episodes).mean())}
            if frames >= settings.init_random_frames:
                updates = max(1, int(episodes.numel() * settings.updates_per_frame))
                metrics.update(sac_update_loop(loss, optimizer, target, replay, updates))
                collector.update_policy_weights_()
            if logger is not None:
                for key, value in metrics.items():
                    logger.log_scalar(key, value, step=frames)
            bar.set_postfix({k: round(v, 3) for k, v in metrics.items()}, refresh=False)
    finally:
        bar.close()
        collector.shutdown()
    return {**metrics, "frames": frames, "stored_episodes": len(storage)}
