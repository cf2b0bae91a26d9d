"""Stage 5: evaluation of every method over seeds, one journal entry per (method, seed) unit, resumable, on any
backend."""

from __future__ import annotations

import csv
import json
import math
import shutil
import time
from pathlib import Path

import torch

from torchrl_fusion._io import atomic_write_json, sha256_of
from torchrl_fusion.backends import LocalBackend, WorkUnit, make_backend
from torchrl_fusion.envs.render import replay_gif
from torchrl_fusion.pipeline.actors import build_actor, reads_no_intent_model
from torchrl_fusion.pipeline.calibration import resolve_fusion, resolve_fusion_settings
from torchrl_fusion.pipeline.config import FUSION_SETTINGS
from torchrl_fusion.pipeline.factories import greedy_episodes, registration
from torchrl_fusion.pipeline.fusion_intent import CONTINUATION_STAGE, intent_module_for, load_fusion_intent
from torchrl_fusion.pipeline.fusion_settings import FusionTransforms
from torchrl_fusion.pipeline.reporting import (
    _calibration_summary,
    _plots,
    _spread,
    episode_metrics,
    fusion_line,
    markdown_table,
    table_columns,
    wish_label,
)
from torchrl_fusion.pipeline.run import RunDirectory, locked_stage, seed_everything
from torchrl_fusion.pipeline.task import load_task_actor
from torchrl_fusion.pipeline.wishes import measures_wish_score

__all__ = [
    "EvaluationPlan",
    "FUSION_FREE_CHECKPOINTS",
    "checkpoint_digests",
    "episode_inputs",
    "evaluate",
    "evaluation_unit",
    "retrained_since",
    "run_plans",
]


def checkpoint_digests(config: dict) -> dict[str, str | None]:
    """The SHA-256 of every checkpoint an evaluation of ``config`` reads, by stage (None: not there).

    A unit's result is reused only while they hold, and ``results.json`` records them, so that a table rendered
    after a checkpoint was retrained says so (:func:`retrained_since`) instead of describing the earlier one.
    """
    run = RunDirectory(config)
    methods = config["evaluate"]["methods"]
    stages = ["task", *([] if reads_no_intent_model(methods) else ["intent"]), *(["morl"] if "morl" in methods else [])]
    stages += ["vae"] if run.find_checkpoint("vae") is not None and "intent" in stages else []
    if "intent" in stages and config["fusion"]["intent_values"] == "task_continuation":  # auto: as resolved
        stages.append(CONTINUATION_STAGE)
    return _digests(run, stages)


def _digests(run: RunDirectory, stages: list[str]) -> dict[str, str | None]:
    paths = {stage: run.find_checkpoint(stage) for stage in stages}
    return {stage: None if path is None else sha256_of(path) for stage, path in paths.items()}


def retrained_since(config: dict, evaluated: dict) -> list[str]:
    """The stages whose checkpoint is no longer the one ``evaluated`` (a run's ``results.json``) was measured on:
    retrained, replaced or missing since. Empty when they all match, or for an evaluation that recorded none."""
    recorded = evaluated.get("checkpoints")
    if not recorded:
        return []
    current = _digests(RunDirectory(config), list(recorded))  # the stages it read, whatever the config evaluates now
    return [stage for stage, digest in recorded.items() if current[stage] != digest]


# The fusion-free baselines act greedily on one network alone (the intent model runs beside DQN and MORL, tracking
# g, but never moves an action; a temperature does not move an argmax), so their episodes depend on its checkpoint
# (RUDDER: the intent model, its config and the VAE it may read), the env and the episodes' seeds only.
FUSION_FREE_CHECKPOINTS = {"dqn": ("task",), "rudder": ("intent", "vae"), "morl": ("morl",)}


_EPISODE_SETTINGS = ("seed", "episodes", "num_envs")  # of ``evaluate``: the rest names methods or draws the tables


def episode_inputs(config: dict, method: str) -> dict:
    """What ``method``'s greedy episodes on seed ``evaluate.seed + i`` depend on, as JSON would read it back.

    DQN, MORL and RUDDER: the env (``num_workers`` included: it seeds the workers), the episode settings and the
    SHA-256 of the checkpoint they act on (RUDDER: with the ``intent`` config). Any other method: the whole config
    (but for its run's name and place, the backend, the methods and the number of seeds) and every checkpoint an
    evaluation reads (:func:`checkpoint_digests`). A unit of an evaluation is reused only while these hold
    (:class:`EvaluationPlan`), so new fusion settings re-run only the fused methods and a retrained intent model
    leaves DQN's and MORL's units as they are; ``dqn_from`` compares DQN's between two runs.
    """
    inputs = {"env": config["env"], "evaluate": {k: config["evaluate"][k] for k in _EPISODE_SETTINGS}}
    if method in FUSION_FREE_CHECKPOINTS:
        inputs["checkpoints"] = _digests(RunDirectory(config), list(FUSION_FREE_CHECKPOINTS[method]))
        inputs.update({"intent": config["intent"]} if method == "rudder" else {})
        if measures_wish_score(config):  # its rows hold the wish's score of the episodes: the wish is an input too
            inputs["wish"] = {"wish": config["intent"]["wish"], "mode": config["intent"]["mode"]}
    else:
        ignored = ("run", "backend", "label", "evaluate")
        inputs.update({k: v for k, v in config.items() if k not in ignored}, checkpoints=checkpoint_digests(config))
    return json.loads(json.dumps(inputs))


def _finite_numbers(value) -> bool:
    """Whether every number in ``value`` (nested dicts and lists) is a finite int or float."""
    if isinstance(value, bool):
        return True
    if isinstance(value, (int, float)):
        return math.isfinite(value)
    if isinstance(value, dict):
        return all(_finite_numbers(v) for v in value.values())
    if isinstance(value, list):
        return all(_finite_numbers(v) for v in value)
    return isinstance(value, str) or value is None


def _journal_problem(saved) -> str | None:
    """What is wrong with an evaluation journal entry (``evaluation/units/*.json``), or None: it must hold the unit's
    ``inputs`` and a ``result`` whose ``metrics`` are finite numbers."""
    if not isinstance(saved, dict) or not {"inputs", "result"} <= set(saved):
        return "not a journal entry (no inputs and result)"
    metrics = saved["result"].get("metrics") if isinstance(saved["result"], dict) else None
    if not isinstance(metrics, dict) or not metrics:
        return "its result has no metrics"
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in metrics.values()):
        return "a metric is not a number"
    if not _finite_numbers(saved["result"]):
        return "a metric or trace is NaN or infinite"
    return None


def evaluation_unit(config: dict, method: str, seed_index: int) -> dict:
    """One unit of an evaluation: ``method`` on seed ``evaluate.seed + seed_index``, ``evaluate.episodes`` episodes.

    ``config``'s fusion settings must be resolved (numbers, see
    :func:`~torchrl_fusion.pipeline.calibration.resolve_fusion`). Reads the run's checkpoints and writes nothing, so that any backend can run it.

    Returns ``{"metrics": {metric: mean over the episodes}, "seconds": its wall time}``, plus ``"replay_gif"`` (bytes, with
    ``evaluate.replays``), and for the first seed ``"trace"`` (static and dynamic: T_ψ and g over the first episode)
    and ``"spreads"`` (dynamic: the mean action-value spreads over legal actions).
    """
    started = time.perf_counter()
    evaluate_cfg, reg = config["evaluate"], registration(config)
    task_actor = load_task_actor(config)
    morl_actor = load_task_actor(config, "morl") if method == "morl" else None
    seed = evaluate_cfg["seed"] + seed_index
    quota = {"episodes": evaluate_cfg["episodes"], "num_envs": evaluate_cfg["num_envs"]}
    seed_everything(seed)
    if (
        method in FUSION_FREE_CHECKPOINTS
        and method != "rudder"
        and RunDirectory(config).find_checkpoint("intent") is None
    ):
        # No intent model yet: the greedy Q-network alone (the same actions: the intent model beside DQN only tracks g).
        episodes = greedy_episodes(config, morl_actor or task_actor, seed=seed, **quota)
    else:
        intent = intent_module_for(config, method)  # RUDDER's unit: the trained model, as its inputs say
        # Numbers already where the plan resolved them; an evaluation of DQN / MORL alone leaves them to this unit.
        settings = resolve_fusion_settings(config)
        actor = build_actor(settings, method, task_actor, intent, morl_actor, action_space=reg.action_space)
        fusion = FusionTransforms.for_actor(settings, intent, method)
        episodes = greedy_episodes(config, actor, seed=seed, fusion=fusion, **quota)
    rows = episode_metrics(config, episodes)
    out = {"metrics": {k: sum(r[k] for r in rows) / len(rows) for k in rows[0]}}
    if evaluate_cfg["replays"] and reg.render is not None:
        out["replay_gif"] = replay_gif(episodes[0], reg.render)
    if seed_index == 0 and method in ("static", "dynamic"):
        # The temperature the actor used: the schedule's (dynamic) or the fixed one (static);
        # g is tracked by DynamicTemperature in both cases.
        first, used = episodes[0], actor.policy_fusion.intent_temperature
        temperature = first["intent_temperature"].reshape(-1).tolist() if used is None else [used] * first.shape[0]
        out["trace"] = {
            "temperature": temperature,
            "g": first["next", "accumulated_intent_reward"].reshape(-1).tolist(),
        }
    if seed_index == 0 and method == "dynamic":
        batch = torch.cat(episodes)
        mask = batch.get("action_mask", None)
        if mask is None:
            mask = torch.ones_like(batch["action_value"], dtype=torch.bool)
        out["spreads"] = {
            "task_q_spread": _spread(batch["action_value"], mask),
            "intent_q_spread": _spread(batch["intent_action_value"], mask),
        }
    out["seconds"] = time.perf_counter() - started
    return out


class EvaluationPlan:
    """An evaluation split into units (one per method and seed), run by any backend, then gathered into its files.

    :meth:`units` lists the units still to run: a unit already finished under the same inputs (what its episodes
    depend on, :func:`episode_inputs`: for the fusion-free baselines the checkpoint they act on, the env and the
    episode settings; for the fused methods the resolved config and every checkpoint's SHA-256) is read back from
    ``evaluation/units/`` instead, so an evaluation interrupted by a crash resumes where it stopped, a larger
    ``evaluate.seeds`` runs only the new seeds and new fusion settings only the fused methods. :meth:`record` writes a finished unit there (atomically);
    :meth:`finish` writes the results (see :func:`evaluate`) and ``config_evaluate.yaml`` beside them, and removes
    ``evaluation/units/``.

    The caller holds the run's ``evaluate`` lock from construction to :meth:`finish`.

    Args:
        config (dict): a validated config; null fusion settings are resolved here (calibrated or the paper's).
        name (str): how the units are named (default: the run directory).
    """

    def __init__(self, config: dict, name: str | None = None) -> None:
        table_columns(config)  # a bad evaluate.columns fails before any episode runs
        self.started = time.perf_counter()
        self.run = RunDirectory(config)
        if reads_no_intent_model(config["evaluate"]["methods"]):  # DQN / MORL alone: no fusion setting is read
            self.config, self.fusion_sources = config, {"settings": {}, "calibration": None}
        else:
            if config["fusion"]["intent_values"] == "task_continuation":
                load_fusion_intent(config)  # fitted here, once, before any unit reads it (auto: by the calibration)
            self.config, self.fusion_sources = resolve_fusion(config)
        self.name = name or config["run"]["dir"]
        evaluate_cfg = self.config["evaluate"]
        self.jobs = [(m, i) for m in evaluate_cfg["methods"] for i in range(evaluate_cfg["seeds"])]
        self.checkpoints = checkpoint_digests(self.config)
        # A unit's key: what its episodes depend on, and whether it draws a replay (written when it finishes).
        self.inputs = {
            method: {**episode_inputs(self.config, method), "replays": evaluate_cfg["replays"]}
            for method in evaluate_cfg["methods"]
        }
        self.journal = self.run.evaluation / "units"
        self.done = {}
        for method, index in self.jobs:
            path = self._unit_path(method, index)
            try:
                saved = json.loads(path.read_text())
            except (OSError, ValueError):
                continue  # not run yet, or torn by a crash: run it (again)
            problem = _journal_problem(saved)
            if problem is not None:
                print(f"[evaluate] {path}: {problem}; the unit runs again.", flush=True)
                continue
            if saved["inputs"] == self.inputs[method]:
                self.done[method, index] = saved["result"]

    def _unit_path(self, method: str, seed_index: int) -> Path:
        return self.journal / f"{method}_seed{self.config['evaluate']['seed'] + seed_index}.json"

    def units(self) -> list[WorkUnit]:
        """The units not finished yet, method by method and seed by seed."""
        seed0, workers = self.config["evaluate"]["seed"], self.config["env"]["num_workers"]
        return [
            WorkUnit(
                f"{self.name}: {method} seed {seed0 + index}",
                evaluation_unit,
                (self.config, method, index),
                num_cpus=max(1, workers),
            )
            for method, index in self.jobs
            if (method, index) not in self.done
        ]

    def record(self, unit: WorkUnit, result: dict) -> None:
        """Keeps a finished unit's result: its replay in ``evaluation/replays/``, the rest in the journal."""
        _, method, index = unit.args
        gif = result.pop("replay_gif", None)
        if gif is not None:
            replays = self.run.evaluation / "replays"
            replays.mkdir(exist_ok=True)
            (replays / f"{method}_seed{self.config['evaluate']['seed'] + index}.gif").write_bytes(gif)
        self.journal.mkdir(exist_ok=True)
        atomic_write_json(self._unit_path(method, index), {"inputs": self.inputs[method], "result": result})
        self.done[method, index] = result

    def _log(self, results: dict) -> None:
        """The resolved fusion settings (with their sources) and each method's mean metrics, to the run's torchrl
        logger (``run.logger``; ``logs/evaluate``)."""
        logger = self.run.logger("evaluate")
        fusion, sources = self.config["fusion"], self.fusion_sources["settings"]
        hparams = {f"fusion.{name}": fusion[name] for name in FUSION_SETTINGS if fusion[name] is not None}
        hparams.update({f"fusion.{name}.source": source for name, source in sources.items()})
        hparams["fusion.operator"] = str(fusion["operator"])
        logger.log_hparams(hparams)
        for method, values in results.items():
            for name, stats in values.items():
                logger.log_scalar(f"{method}/{name}", stats["mean"], step=0)

    def finish(self) -> dict:
        """Writes ``results.{json,csv,md}`` and the plots from the finished units; returns what :func:`evaluate` does."""
        missing = [job for job in self.jobs if job not in self.done]
        if missing:
            raise RuntimeError(f"{self.name}: units {missing} have not finished.")
        # Written with the results, not when the evaluation starts: it describes results.json (what dqn_from
        # compares), and an evaluation stopped before its units finish leaves the last finished one's.
        self.run.save_config("evaluate")
        config, evaluate_cfg, reg = self.config, self.config["evaluate"], registration(self.config)
        per_seed = {m: [] for m in evaluate_cfg["methods"]}
        traces, spreads = {}, {}
        for method, index in self.jobs:
            unit = self.done[method, index]
            per_seed[method].append(unit["metrics"])
            traces.update({method: unit["trace"]} if "trace" in unit else {})
            spreads.update(unit.get("spreads", {}))
        results = {}
        for method, seeds in per_seed.items():
            results[method] = {}
            for name in seeds[0]:
                values = torch.tensor([s[name] for s in seeds])
                results[method][name] = {"mean": float(values.mean()), "std": float(values.std(unbiased=False))}
        out = self.run.evaluation
        table = markdown_table(config, results)
        seeds = [evaluate_cfg["seed"] + i for i in range(evaluate_cfg["seeds"])]
        scale = f"{evaluate_cfg['seeds']} seeds × {evaluate_cfg['episodes']} episodes"
        fusion = fusion_line(config["fusion"], self.fusion_sources["settings"])
        calibration = _calibration_summary(self.fusion_sources["calibration"])
        (out / "results.md").write_text(
            f"{reg.name}, {wish_label(config)}, {config['intent']['feedback']} feedback, {scale} "
            f"(seeds {seeds[0]}…{seeds[-1]})\n\n"
            f"{table}\n\nFusion: {fusion}.\n"
        )
        (out / "results.json").write_text(
            json.dumps(
                {
                    "results": results,
                    "spreads": spreads,
                    "fusion": config["fusion"],
                    "fusion_sources": self.fusion_sources["settings"],
                    "calibration": calibration,
                    "scale": scale,
                    "seeds": seeds,
                    "checkpoints": self.checkpoints,  # what it measured: see retrained_since
                    # The units' own times summed: the evaluation's cost on one CPU, whichever backend ran it.
                    "seconds": round(sum(unit.get("seconds", 0.0) for unit in self.done.values()), 1),
                    "wall_seconds": round(time.perf_counter() - self.started, 1),
                    "per_seed": per_seed,
                    "traces": traces,
                },
                indent=2,
            )
        )
        with open(out / "results.csv", "w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(["method", "metric", "mean", "std"])
            for method, values in results.items():
                for name, stats in values.items():
                    writer.writerow([method, name, stats["mean"], stats["std"]])
        _plots(config, results, traces, out)
        self._log(results)
        shutil.rmtree(self.journal, ignore_errors=True)  # results.json holds it all now
        return {
            "results": results,
            "per_seed": per_seed,
            "spreads": spreads,
            "table": table,
            "fusion": config["fusion"],
            "fusion_sources": self.fusion_sources["settings"],
            "calibration": calibration,
        }


def run_plans(plans: list[EvaluationPlan], backend=None) -> list[dict]:
    """Runs the units of several evaluations as one batch on ``backend`` (default: local), then finishes each."""
    backend = backend or LocalBackend()
    owned = [(unit, plan) for plan in plans for unit in plan.units()]
    owner = {unit.key: plan for unit, plan in owned}
    units = [unit for unit, _ in owned]
    for unit, result in backend.run(units, desc="evaluate"):
        owner[unit.key].record(unit, result)
    return [plan.finish() for plan in plans]


@locked_stage("evaluate")
def evaluate(config: dict, backend=None) -> dict:
    """Runs every method of ``evaluate.methods`` over ``evaluate.seeds`` seeds × ``evaluate.episodes`` episodes.

    Null fusion settings are first calibrated from the stored data (``fusion.calibrate``, see
    :mod:`torchrl_fusion.pipeline.calibration`) or set to the paper's.
    The actors run greedily inside torchrl collectors over batched envs, one unit per method and seed
    (:func:`evaluation_unit`) on ``backend`` (default: the config's ``backend`` section; see
    :mod:`torchrl_fusion.backends`); the results do not depend on the backend. Writes ``evaluation/results.csv``,
    ``results.json``, ``results.md`` and the plots ``metrics.png`` and ``temperature_trace.png``
    (T_ψ and g over the first episode, dynamic vs static). Returns the results by method and metric.

    Examples:
        >>> from torchrl_fusion.pipeline import load_config
        >>> evaluate(load_config("quickstart", ["run.dir=runs/quickstart", "backend.name=ray"]))  # doctest: +SKIP
    """
    if backend is None:
        backend = make_backend(config.get("backend"))
    return run_plans([EvaluationPlan(config)], backend)[0]
