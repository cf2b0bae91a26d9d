"""Stage 5: evaluation of every method over seeds, with the paper's metrics, tables and plots."""
from __future__ import annotations

import csv
import json
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import torch  # noqa: E402
from tensordict import TensorDictBase  # noqa: E402
from torchrl.envs.utils import ExplorationType  # noqa: E402
from tqdm.auto import tqdm  # noqa: E402

from torchrl_fusion.envs.regions import HIGHWAY_LANES  # noqa: E402
from torchrl_fusion.modules import FUSION_OPERATORS, FusedActor, FusionOperator  # noqa: E402
from torchrl_fusion.pipeline.factories import import_object, make_collector  # noqa: E402
from torchrl_fusion.pipeline.intent import load_intent_model  # noqa: E402
from torchrl_fusion.pipeline.run import RunDirectory, seed_everything  # noqa: E402
from torchrl_fusion.pipeline.task import load_task_actor  # noqa: E402

__all__ = ["METHODS", "METRICS", "EXTRA_METRICS", "build_actor", "episode_metrics", "evaluate", "markdown_table", "metric_directions", "shown_in_mode", "table_columns"]

METHODS = ("dqn", "rudder", "morl", "static", "dynamic", "product", "mixture", "entropy_threshold", "entropy_weighted")

# Per environment: (metric name, higher is better), the columns of the paper's main table for it.
METRICS = {
    "grid": [("desired_visits", True), ("undesired_visits", False), ("score", True)],
    "highway": [("desired_lane_visits", True), ("undesired_lane_visits", False), ("hits", False), ("score", True)],
    "pong": [("desired_percent", True), ("score", True)],
}
# Further metrics every evaluation records (``evaluate.columns`` puts them in the table):
# grid ``desired_reached`` — the fraction of episodes that enter the desired region at least once (the checkpoint
# reading of preference); Highway ``desired_lane_percent`` and ``speed_violations_percent`` — % of an episode's
# steps in the preferred lane / above the speed limit (the conflict and binary tables' columns).
EXTRA_METRICS = {
    "grid": [("desired_reached", True)],
    "highway": [("desired_lane_percent", True), ("speed_violations_percent", False)],
    "pong": [],
}
# The columns each preference mode reports (as in the paper, "--" otherwise).
MODE_METRICS = {
    "preference": {"desired_visits", "desired_lane_visits", "desired_percent", "desired_reached", "desired_lane_percent"},
    "avoidance": {"undesired_visits", "undesired_lane_visits"},
    "mixed": {"desired_visits", "undesired_visits", "desired_lane_visits", "undesired_lane_visits", "desired_percent",
              "desired_reached", "desired_lane_percent"},
}


def shown_in_mode(name: str, mode: str) -> bool:
    """Whether metric ``name`` belongs in a ``mode`` table (a mode-specific metric of another mode shows as "--")."""
    return name not in {m for ms in MODE_METRICS.values() for m in ms} or name in MODE_METRICS[mode]


def metric_directions(env_name: str) -> dict[str, bool]:
    """Every metric of ``env_name`` → whether higher is better."""
    return dict(METRICS[env_name] + EXTRA_METRICS[env_name])


def _fusion_operator(config: dict) -> str | FusionOperator:
    fusion = config["fusion"]
    operator = fusion.get("operator", "geometric")
    if operator in FUSION_OPERATORS:
        return operator
    target = import_object(operator)  # a user's operator, by import path
    return target(**fusion.get("operator_kwargs", {})) if isinstance(target, type) else target


def build_actor(config: dict, method: str, task_actor, intent, morl_actor=None) -> FusedActor:
    """The fused actor configured as ``method`` (one of :data:`METHODS`)."""
    fusion = config["fusion"]
    static = fusion.get("static_temperature") or fusion["t_max"] / 2
    common = dict(task_temperature=fusion["t_task"])
    task_values = task_actor.module[0]
    if method == "dqn":
        return FusedActor(task_values, intent, fusion="task", intent_temperature=static, **common)
    if method == "morl":
        if morl_actor is None:
            raise ValueError("method 'morl' needs the MORL checkpoint (run train_morl first).")
        return FusedActor(morl_actor.module[0], intent, fusion="task", intent_temperature=static, **common)
    if method == "rudder":
        return FusedActor(task_values, intent, fusion="intent", intent_temperature=fusion["t_min"], **common)
    if method == "static":
        return FusedActor(task_values, intent, fusion=_fusion_operator(config), intent_temperature=static, **common)
    if method == "dynamic":
        return FusedActor(task_values, intent, fusion=_fusion_operator(config), **common)
    if method in ("product", "mixture", "entropy_threshold", "entropy_weighted"):
        return FusedActor(task_values, intent, fusion=method, intent_temperature=static, **common)
    raise ValueError(f"unknown method {method!r}; choose from {METHODS}.")


def _split(batch: TensorDictBase) -> list[TensorDictBase]:
    done = batch["next", "done"].reshape(-1)
    ends = (done.nonzero().squeeze(-1) + 1).tolist()
    starts = [0] + ends[:-1]
    return [batch[s:e] for s, e in zip(starts, ends)]


def episode_metrics(env_name: str, episode: TensorDictBase, speed_limit: float | None = None) -> dict:
    """The paper's metrics of one episode (see :data:`METRICS`, :data:`EXTRA_METRICS`), from its per-step signals.

    ``speed_limit`` (Highway) is the conflict experiment's limit; defaults to ``HIGHWAY_LANES.speed_limit``.
    """
    nxt = episode["next"]
    steps = episode.shape[0]
    desired = nxt["in_desired"].float().sum().item()
    undesired = nxt["in_undesired"].float().sum().item()
    reward = nxt["reward"].float()
    if env_name == "grid":
        return {"desired_visits": desired, "undesired_visits": undesired, "score": float(nxt["terminated"].any()),
                "desired_reached": float(desired > 0)}
    if env_name == "highway":
        limit = HIGHWAY_LANES.speed_limit if speed_limit is None else speed_limit
        return {"desired_lane_visits": desired, "undesired_lane_visits": undesired,
                "hits": nxt["crashed"].float().sum().item(), "score": reward.sum().item(),
                "desired_lane_percent": 100.0 * desired / steps,
                "speed_violations_percent": 100.0 * (nxt["speed"] > limit).float().sum().item() / steps}
    if env_name == "pong":
        return {"desired_percent": 100.0 * desired / steps, "score": reward[-1].item()}
    raise ValueError(f"unknown env {env_name!r}.")


@torch.no_grad()
def _run_method(config: dict, actor: FusedActor, intent, seed: int, episodes: int) -> list[TensorDictBase]:
    """``episodes`` complete episodes of ``actor``: the first ones of every sub-environment, spread evenly over them.

    A fixed quota per sub-env (not the first ``episodes`` to finish anywhere) makes the sample depend only on the
    seeds: not on how fast collector workers run, and not on episode length (the first episodes to finish are the
    short ones). Sub-envs that filled their quota keep stepping until all have; those steps are dropped.
    """
    num_envs = min(config["evaluate"]["num_envs"], episodes)
    collector = make_collector(config, actor, num_envs=num_envs, seed=seed, fusion_state=(intent.hidden_size, intent.keys.state),
                               frames_per_batch=num_envs * 50, total_frames=-1, exploration_type=ExplorationType.DETERMINISTIC)
    chunks, completed, quota = [], None, None
    try:
        for batch in collector:
            # [sub-env, time]: a MultiSyncCollector stacks its workers' [sub-env, time] batches in worker order.
            batch = batch.reshape(-1, batch.shape[-1]).exclude("collector").clone()  # collectors reuse their buffers
            if quota is None:
                rows = batch.shape[0]
                quota = torch.full((rows,), episodes // rows)
                quota[: episodes % rows] += 1
                completed = torch.zeros(rows, dtype=torch.long)
            chunks.append(batch)
            completed += batch["next", "done"].reshape(batch.shape).sum(-1)
            if bool((completed >= quota).all()):
                break
    finally:
        collector.shutdown()
    stream = torch.cat(chunks, dim=1)
    return [episode for row, count in zip(stream, quota.tolist()) for episode in _split(row)[:count]]


def _spread(values: torch.Tensor, mask: torch.Tensor) -> float:
    high = values.masked_fill(~mask, -float("inf")).amax(-1)
    low = values.masked_fill(~mask, float("inf")).amin(-1)
    return float((high - low).mean())


def table_columns(config: dict) -> list[tuple[str, bool]]:
    """The table's columns: ``evaluate.columns`` if set, else the paper's main-table columns (:data:`METRICS`)."""
    env_name = config["env"]["name"]
    directions = metric_directions(env_name)
    names = config["evaluate"].get("columns") or [name for name, _ in METRICS[env_name]]
    unknown = [name for name in names if name not in directions]
    if unknown:
        raise ValueError(f"evaluate.columns names unknown metrics {unknown} for {env_name!r}; choose from {sorted(directions)}.")
    return [(name, directions[name]) for name in names]


def markdown_table(config: dict, results: dict) -> str:
    """The paper's layout: one row per method, ``mean ± std`` over seeds per metric."""
    mode = config["intent"]["mode"]
    columns = table_columns(config)
    header = ["Method"] + [f"{name.replace('_', ' ')} {'↑' if up else '↓'}" for name, up in columns]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for method, values in results.items():
        cells = [method]
        for name, _ in columns:
            shown = shown_in_mode(name, mode)
            cells.append(f"{values[name]['mean']:.3f} ± {values[name]['std']:.3f}" if shown else "--")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _plots(config: dict, results: dict, traces: dict, out_dir) -> None:
    metrics = table_columns(config)
    figure, axes = plt.subplots(1, len(metrics), figsize=(4 * len(metrics), 3.2), squeeze=False)
    axes = axes[0]
    for axis, (name, _) in zip(axes, metrics):
        methods = list(results)
        axis.bar(methods, [results[m][name]["mean"] for m in methods], yerr=[results[m][name]["std"] for m in methods])
        axis.set_title(name.replace("_", " "))
        axis.tick_params(axis="x", rotation=45)
    figure.tight_layout()
    figure.savefig(out_dir / "metrics.png", dpi=100)
    plt.close(figure)
    if traces:
        figure, (top, bottom) = plt.subplots(2, 1, figsize=(6, 5), sharex=True)
        for method, trace in traces.items():
            top.plot(trace["temperature"], label=method)
            bottom.plot(trace["g"], label=method)
        top.set_ylabel("T_ψ")
        bottom.set_ylabel("g")
        bottom.set_xlabel("step")
        top.legend()
        figure.tight_layout()
        figure.savefig(out_dir / "temperature_trace.png", dpi=100)
        plt.close(figure)


def evaluate(config: dict) -> dict:
    """Runs every method of ``evaluate.methods`` over ``evaluate.seeds`` seeds × ``evaluate.episodes`` episodes.

    The actors run greedily inside torchrl collectors over batched envs. Writes ``evaluation/results.csv``,
    ``results.json``, ``results.md`` and the plots ``metrics.png`` and ``temperature_trace.png``
    (T_ψ and g over the first episode, dynamic vs static). Returns the results by method and metric.
    """
    evaluate_cfg = config["evaluate"]
    env_name = config["env"]["name"]
    for method in evaluate_cfg["methods"]:
        if method not in METHODS:
            raise ValueError(f"unknown method {method!r} in evaluate.methods; choose from {METHODS}.")
    table_columns(config)  # a bad evaluate.columns fails before any episode runs
    started = time.perf_counter()
    run = RunDirectory(config)
    run.save_config("evaluate")
    task_actor = load_task_actor(config)
    intent = load_intent_model(config)
    morl_actor = load_task_actor(config, "morl") if "morl" in evaluate_cfg["methods"] else None
    results, traces, spreads = {}, {}, {}
    jobs = [(m, s) for m in evaluate_cfg["methods"] for s in range(evaluate_cfg["seeds"])]
    per_seed = {m: [] for m in evaluate_cfg["methods"]}
    for method, seed_index in tqdm(jobs, desc="evaluate", mininterval=2.0):
        seed = evaluate_cfg["seed"] + seed_index
        seed_everything(seed)
        actor = build_actor(config, method, task_actor, intent, morl_actor)
        episodes = _run_method(config, actor, intent, seed, evaluate_cfg["episodes"])
        speed_limit = config["intent"].get("speed_limit")
        rows = [episode_metrics(env_name, episode, speed_limit) for episode in episodes]
        per_seed[method].append({k: sum(r[k] for r in rows) / len(rows) for k in rows[0]})
        if seed_index == 0:
            first = episodes[0]
            if method in ("static", "dynamic"):
                # The temperature the actor used: the schedule's (dynamic) or the fixed one (static);
                # g is tracked by DynamicTemperature in both cases.
                used = actor.policy_fusion.intent_temperature
                temperature = first["intent_temperature"].reshape(-1).tolist() if used is None else [used] * first.shape[0]
                traces[method] = {"temperature": temperature, "g": first["next", "accumulated_intent_reward"].reshape(-1).tolist()}
            if method == "dynamic":
                batch = torch.cat(episodes)
                mask = batch["action_mask"]
                spreads = {"task_q_spread": _spread(batch["action_value"], mask), "intent_q_spread": _spread(batch["intent_action_value"], mask)}
    for method, seeds in per_seed.items():
        results[method] = {}
        for name in metric_directions(env_name):
            values = torch.tensor([s[name] for s in seeds])
            results[method][name] = {"mean": float(values.mean()), "std": float(values.std(unbiased=False))}
    out = run.evaluation
    table = markdown_table(config, results)
    scale = f"{evaluate_cfg['seeds']} seeds × {evaluate_cfg['episodes']} episodes"
    (out / "results.md").write_text(f"{env_name}, {config['intent']['mode']} mode, {config['intent']['feedback']} feedback, {scale}\n\n{table}\n")
    (out / "results.json").write_text(json.dumps({"results": results, "spreads": spreads, "fusion": config["fusion"],
                                                   "scale": scale, "seconds": round(time.perf_counter() - started, 1),
                                                   "per_seed": per_seed, "traces": traces}, indent=2))
    with open(out / "results.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["method", "metric", "mean", "std"])
        for method, values in results.items():
            for name, stats in values.items():
                writer.writerow([method, name, stats["mean"], stats["std"]])
    _plots(config, results, traces, out)
    return {"results": results, "spreads": spreads, "table": table}
