"""Baseline rows borrowed from another run of the same checkpoints (``baselines_from``, ``dqn_from``), checked to be
still valid for this run."""

from __future__ import annotations

import json
from pathlib import Path

import yaml

from torchrl_fusion.pipeline.config import METHODS
from torchrl_fusion.pipeline.evaluation import FUSION_FREE_CHECKPOINTS, episode_inputs, retrained_since
from torchrl_fusion.pipeline.run import RunDirectory
from torchrl_fusion.reproduction.manifest import expand_sweeps, run_config

__all__ = []


_FUSION_FREE = tuple(FUSION_FREE_CHECKPOINTS)
"""Methods whose greedy actions do not depend on the fusion settings (task-only, intent-only argmax, MORL's own Q)."""


def _dqn_inputs(config: dict) -> dict:
    """What DQN's greedy episodes depend on: the task checkpoint, the env (``num_workers`` included: it seeds the
    workers) and the evaluation's seeds and lengths — as the run was evaluated (its ``config_evaluate.yaml``, which
    holds command-line overrides such as ``env.num_workers=1``), else as configured."""
    saved = RunDirectory(config).path / "config_evaluate.yaml"
    evaluated = yaml.safe_load(saved.read_text()) if saved.exists() else config
    # The task checkpoint where the run finds it now (whether it changed since is retrained_since's question).
    inputs = episode_inputs({**evaluated, "run": config["run"]}, "dqn")
    return {**inputs, "seeds": evaluated["evaluate"]["seeds"]}


def _with_borrowed_baselines(
    results_dir: Path,
    folder: str,
    table: dict,
    spec: dict,
    evaluated: dict,
    config: dict | None = None,
    _depth: int = 0,
) -> tuple[dict, dict[str, str]]:
    """``evaluated`` (a run's ``results.json``) with its ``results`` and ``per_seed`` completed from other runs of the
    table, and the methods borrowed (method → the run they come from):

    - ``baselines_from: <run>``: the fusion-free methods (:data:`_FUSION_FREE`) of that run (same checkpoints and
      seeds, so they would be the same episodes): how a calibrated twin shares its hand-tuned run's baselines;
    - ``dqn_from: <run>``: DQN alone, from a run with another wish on the same task policy (every metric is measured
      for every method, and DQN reads only the task checkpoint); refused unless the task checkpoint, env and
      evaluation seeds match (:func:`_dqn_inputs`).

    A borrowed run's own borrowings are followed (a calibrated twin of a run that borrows DQN gets it too).
    The result's ``"stale"`` lists the checkpoints retrained since the rows were measured (
    :func:`~torchrl_fusion.pipeline.evaluation.retrained_since`), the run's own (``"intent"``) and its sources' (``"intent of 'mixed'"``).
    ``config`` is the run's config where the caller has it (else it is composed here).
    """
    own_config = config if config is not None else run_config(results_dir, folder, spec)[0]
    evaluated = {**evaluated, "stale": retrained_since(own_config, evaluated)}
    rules = (("dqn_from", ("dqn",)), ("baselines_from", _FUSION_FREE))
    sources = [(spec[key], methods, key) for key, methods in rules if spec.get(key)]
    if not sources:
        return evaluated, {}
    runs = table.get("runs") or expand_sweeps(table)
    if _depth > len(runs):
        raise ValueError(f"{folder}/{spec['name']}: baselines_from / dqn_from form a cycle.")
    borrowed, loaded = {}, {}  # method → the run it comes from, and that run's (completed) results
    for source, methods, key in sources:
        other_spec = next((r for r in runs if r["name"] == source), None)
        if other_spec is None:
            raise ValueError(f"{folder}/{spec['name']}: {key} names {source!r}, not a run of this table.")
        other_config, _ = run_config(results_dir, folder, other_spec)
        path = Path(other_config["run"]["dir"]) / "evaluation" / "results.json"
        if not path.exists():
            continue
        other, _ = _with_borrowed_baselines(
            results_dir, folder, table, other_spec, json.loads(path.read_text()), other_config, _depth + 1
        )
        if key == "dqn_from":
            mine, theirs = _dqn_inputs(own_config), _dqn_inputs(other_config)
            if mine != theirs:
                changed = sorted(k for k in mine if mine[k] != theirs[k])
                raise ValueError(
                    f"{folder}/{spec['name']}: dqn_from {source!r} evaluated DQN on other inputs (changed: {changed}); "
                    "evaluate DQN in this run instead."
                )
        for method in methods:
            if method in other["results"] and method not in evaluated["results"] and method not in borrowed:
                borrowed[method] = source
                loaded[method] = other
    merged = {"stale": list(evaluated["stale"])}
    for source in dict.fromkeys(borrowed.values()):
        methods = [m for m in borrowed if borrowed[m] == source]
        # DQN's rows read the task checkpoint only; the other baselines share every checkpoint with the source.
        relevant = [s for s in loaded[methods[0]]["stale"] if methods != ["dqn"] or s.split(" ")[0] == "task"]
        merged["stale"] += [s if " of " in s else f"{s} of {source!r}" for s in relevant]
    for part in ("results", "per_seed"):
        joined = {
            **evaluated.get(part, {}),
            **{m: loaded[m][part][m] for m in borrowed if m in loaded[m].get(part, {})},
        }
        merged[part] = {m: joined[m] for m in sorted(joined, key=METHODS.index)}
    return {**evaluated, **merged}, borrowed


def _stale_text(stale: list[str]) -> str:
    """``["intent", "morl of 'mixed'"]`` → what a stale run's table says about it."""
    return f"checkpoints changed since this evaluation ({', '.join(stale)})"
