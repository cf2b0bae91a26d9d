"""Environment throughput (grid, Pong) and collection scaling on Highway."""

from __future__ import annotations

import functools
import time

import torch
from torchrl.collectors import Collector, MultiSyncCollector
from torchrl.envs import ParallelEnv

from torchrl_fusion.envs import GridNavigationEnv, PongEnv, make_highway_env


def _steps_per_s(env, steps: int, actions: int) -> float:
    td = env.reset()
    for _ in range(10):
        td["action"] = torch.randint(actions, env.batch_size)
        _, td = env.step_and_maybe_reset(td)
    start = time.perf_counter()
    for _ in range(steps):
        td["action"] = torch.randint(actions, env.batch_size)
        _, td = env.step_and_maybe_reset(td)
    return env.batch_size.numel() * steps / (time.perf_counter() - start)


def batched_throughput(batches=(1, 64, 1024)) -> list[dict]:
    rows = []
    for batch in batches:
        steps = 300 if batch < 1024 else 100
        rows.append(
            {
                "env": "grid pixels",
                "batch": batch,
                "steps_per_s": _steps_per_s(GridNavigationEnv(batch_size=[batch]), steps, 4),
            }
        )
        rows.append(
            {
                "env": "grid coordinates",
                "batch": batch,
                "steps_per_s": _steps_per_s(GridNavigationEnv(batch_size=[batch], pixels=False), steps, 4),
            }
        )
        rows.append(
            {"env": "pong", "batch": batch, "steps_per_s": _steps_per_s(PongEnv(batch_size=[batch], seed=0), steps, 3)}
        )
    return rows


def _collector_rate(make, frames: int) -> float:
    collector = make()
    iterator = iter(collector)
    next(iterator)  # warm-up: process start, first reset
    start, count = time.perf_counter(), 0
    for batch in iterator:
        count += batch.numel()
        if count >= frames:
            break
    rate = count / (time.perf_counter() - start)
    collector.shutdown()
    return rate


def highway_scaling(frames: int = 300) -> dict:
    """Random-policy collection on Highway with 1 and 2 workers, in the configurations torchrl offers."""
    factories = [functools.partial(make_highway_env, seed=i) for i in range(2)]
    rates = {
        "Collector, 1 env": _collector_rate(
            lambda: Collector(factories[0], None, frames_per_batch=50, total_frames=-1), frames // 2
        ),
        "MultiSyncCollector, 2 workers": _collector_rate(
            lambda: MultiSyncCollector(factories, None, frames_per_batch=100, total_frames=-1), frames
        ),
        "Collector over ParallelEnv(2)": _collector_rate(
            lambda: Collector(
                ParallelEnv(2, factories, mp_start_method="spawn"), None, frames_per_batch=100, total_frames=-1
            ),
            frames,
        ),
        "Collector over ParallelEnv(2, use_buffers=False)": _collector_rate(
            lambda: Collector(
                ParallelEnv(2, factories, mp_start_method="spawn", use_buffers=False),
                None,
                frames_per_batch=100,
                total_frames=-1,
            ),
            frames,
        ),
    }
    base = rates["Collector, 1 env"]
    return {"steps_per_s": rates, "speedup_vs_1": {k: v / base for k, v in rates.items()}}
