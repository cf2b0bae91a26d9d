"""Complete episodes from a torchrl collector: the first ones of every sub-environment, a fixed quota each."""

from __future__ import annotations

from typing import Callable, Mapping

import torch
from tensordict import TensorDictBase
from torchrl.collectors import Collector
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType

from torchrl_fusion.envs.registration import episode_return

__all__ = ["collect_episodes", "evaluate_policy", "split_episodes"]


def split_episodes(stream: TensorDictBase) -> list[TensorDictBase]:
    """The complete episodes of one sub-environment's ``[T]`` stream of steps (delimited by ``("next", "done")``);
    the unfinished tail is dropped."""
    done = stream.get(("next", "done")).reshape(-1)
    ends = (done.nonzero().squeeze(-1) + 1).tolist()
    starts = [0] + ends[:-1]
    return [stream[s:e] for s, e in zip(starts, ends)]


@torch.no_grad()
def collect_episodes(collector, episodes: int) -> list[TensorDictBase]:
    """``episodes`` complete episodes from ``collector``: the first ones of every sub-environment, spread evenly.

    A fixed quota per sub-environment (not the first ``episodes`` to finish anywhere) makes the sample depend only
    on the seeds: not on how fast collector workers run, and not on episode length (the first episodes to finish
    are the short ones — on Highway, the crashes). Sub-environments that filled their quota keep stepping until all
    have; those steps are dropped. The collector is shut down on return.

    Args:
        collector: a torchrl ``Collector`` or ``MultiSyncCollector`` yielding ``[*sub-envs, time]`` batches
            (``total_frames=-1`` lets it run until the quota is met).
        episodes (int): how many episodes in all (``episodes // n`` per sub-environment, the first ``episodes % n``
            sub-environments one more).

    Returns a list of ``[T_i]`` tensordicts, sub-environment by sub-environment, each in order.
    """
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}.")
    chunks, completed, quota = [], None, None
    try:
        for batch in collector:
            # [sub-env, time]: a MultiSyncCollector stacks its workers' [sub-env, time] batches in worker order.
            batch = batch.reshape(-1, batch.shape[-1]).exclude("collector").clone()  # collectors reuse their buffers
            if quota is None:
                rows = batch.shape[0]  # with more sub-environments than episodes, the last ones contribute none
                quota = torch.full((rows,), episodes // rows)
                quota[: episodes % rows] += 1
                completed = torch.zeros(rows, dtype=torch.long)
            chunks.append(batch)
            completed += batch.get(("next", "done")).reshape(batch.shape).sum(-1)
            if bool((completed >= quota).all()):
                break
    finally:
        collector.shutdown()
    if quota is None:
        raise RuntimeError("the collector yielded no batch.")
    stream = torch.cat(chunks, dim=1)
    return [episode for row, count in zip(stream, quota.tolist()) for episode in split_episodes(row)[:count]]


def evaluate_policy(
    create_env_fn: Callable[[], EnvBase] | EnvBase,
    policy,
    episodes: int,
    *,
    metrics: Mapping[str, Callable[[TensorDictBase], float]] | None = None,
    frames_per_batch: int | None = None,
    exploration_type: ExplorationType = ExplorationType.DETERMINISTIC,
) -> dict:
    """Runs ``policy`` on a batched env until every sub-environment has given its quota of complete episodes.

    Greedy by default (the paper's evaluation). Works with any torchrl env and policy: the fused actor, a
    ``QValueActor``, or a random policy (``policy=None``).

    Args:
        create_env_fn (callable or EnvBase): the env (batch size ``[n]`` for ``n`` sub-environments), or its factory.
        policy: a ``TensorDictModule`` (or ``None`` for random actions).
        episodes (int): the number of complete episodes, spread over the sub-environments.

    Keyword Args:
        metrics (mapping, optional): ``name → (episode [T] → float)``; defaults to ``{"return": Σ reward}``.
        frames_per_batch (int, optional): collector batch size; defaults to 50 steps per sub-environment.
        exploration_type (ExplorationType, optional): defaults to ``DETERMINISTIC`` (greedy).

    Returns a dict with ``"episodes"`` (the list of episodes), ``"per_episode"`` (metric name → list of values) and
    ``"mean"`` (metric name → mean over episodes).

    Examples:
        >>> from torchrl_fusion.testing import LineWorldEnv
        >>> out = evaluate_policy(LineWorldEnv(batch_size=[2], max_steps=5), None, episodes=4)
        >>> len(out["episodes"]), sorted(out["mean"])
        (4, ['return'])
    """
    env = create_env_fn if isinstance(create_env_fn, EnvBase) else create_env_fn()
    sub_envs = max(1, env.batch_size.numel())
    collector = Collector(
        env,
        policy,
        frames_per_batch=frames_per_batch or 50 * sub_envs,
        total_frames=-1,
        exploration_type=exploration_type,
        auto_register_policy_transforms=False,
    )
    found = collect_episodes(collector, episodes)
    metrics = dict(metrics) if metrics is not None else {"return": episode_return}
    per_episode = {name: [float(fn(episode)) for episode in found] for name, fn in metrics.items()}
    return {
        "episodes": found,
        "per_episode": per_episode,
        "mean": {name: sum(values) / len(values) for name, values in per_episode.items()},
    }
