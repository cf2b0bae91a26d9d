"""The driver: train what each table's runs list and do not hold yet, evaluate every run, render the tables."""

from __future__ import annotations

import contextlib
import json
import time
from pathlib import Path

import yaml

from torchrl_fusion._io import atomic_write_json
from torchrl_fusion.backends import LocalBackend, WorkUnit
from torchrl_fusion.data import resize_trajectories
from torchrl_fusion.pipeline.config import ConfigError
from torchrl_fusion.pipeline.evaluation import EvaluationPlan, run_plans
from torchrl_fusion.pipeline.intent import train_intent, train_vae
from torchrl_fusion.pipeline.morl import train_morl
from torchrl_fusion.pipeline.run import RunDirectory
from torchrl_fusion.pipeline.task import train_task
from torchrl_fusion.reproduction.artefacts import write_checkpoint_manifest
from torchrl_fusion.reproduction.baselines import _with_borrowed_baselines
from torchrl_fusion.reproduction.manifest import RESULTS_DIR, configs_loaded_once, expand_sweeps, run_config
from torchrl_fusion.reproduction.render import _training_summary, render_calibration, render_summary, render_table

__all__ = ["reproduce"]


STAGES = {"task": train_task, "vae": train_vae, "intent": train_intent, "morl": train_morl}


def _train_stage(stage: str, config: dict) -> float:
    """A training unit: ``stage`` of ``config``'s run (skipped or resumed by the stage itself); returns its seconds."""
    start = time.perf_counter()
    STAGES[stage](config)
    if stage == "task":  # published compact (files sized to the stored steps), before the stages that read it start
        resize_trajectories(Path(config["run"]["dir"]) / "trajectories")
    return time.perf_counter() - start


def _training_units(items: list[dict]) -> list[WorkUnit]:
    """The training stages of the chosen runs, as units in dependency order: a run's stages one after another, each
    after every stage of the runs it inherits from (its task policy, its intent model) that trains in this batch."""
    units, by_dir = [], {}
    for item in items:
        if not item["chosen"]:
            continue
        run_dir, after = Path(item["config"]["run"]["dir"]), []
        for inherited in item["config"]["run"].get("inherit", []):
            after += by_dir.get(Path(inherited).resolve(), [])
        own = []
        for stage in item["spec"].get("train", []):
            if stage != "task" and (run_dir / "checkpoints" / f"{stage}.pt").exists():
                continue
            key = f"{item['name']}: train {stage}"
            units.append(WorkUnit(key, _train_stage, (stage, item["config"]), after=[*after, *own]))
            own.append(key)
        by_dir[run_dir.resolve()] = own
    return units


def _resumes(stage: str, config: dict) -> bool:
    """Whether ``stage`` continues (or skips) earlier work in its run: a progress or a published checkpoint exists."""
    checkpoints = Path(config["run"]["dir"]) / "checkpoints"
    return (checkpoints / f"{stage}_progress.pt").exists() or (checkpoints / f"{stage}.pt").exists()


def _record_timing(run_dir: Path, stage: str, seconds: float, resumed: bool) -> None:
    """Adds a stage's seconds to ``timings.json``: to the earlier attempts' when it resumed them, else afresh."""
    path = run_dir / "timings.json"
    timings = json.loads(path.read_text()) if path.exists() else {}
    timings[stage] = (timings.get(stage, 0.0) if resumed else 0.0) + seconds
    atomic_write_json(path, timings)


def reproduce(
    only: list[str] | None = None,
    train: bool = False,
    evaluate_runs: bool = True,
    overrides: list[str] = (),
    results_dir: str | Path = RESULTS_DIR,
    backend=None,
    log=print,
) -> dict:
    """Evaluates (and with ``train=True`` first trains) every run of ``<results_dir>/manifest.yaml``'s tables.

    The configs' ``run.dir`` and ``run.inherit`` paths are relative to the working directory (the repository
    root for the committed ``results/``). The work is split into units — each run's training stages (in dependency
    order: task policies before the intent models and MORL baselines that read them), then one unit per run, method
    and seed — and run on ``backend``; the driver writes every result, so the tables do not depend on the backend.

    Args:
        only (list of str, optional): table folders (``"grid_table2"``) or single runs (``"grid_table2/avoidance"``)
            to process; a folder's other runs keep their last evaluation in its table.
        train (bool): train the stages each run lists under ``train`` that it has no checkpoint for.
        evaluate_runs (bool): evaluate the runs (``False``: only rewrite the tables from their last evaluation).
        overrides (list of str): ``section.key=value`` applied to every run's config, e.g. a larger scale
            (``evaluate.seeds=10``, ``evaluate.episodes=300``) or more collector workers (``env.num_workers=8``).
        results_dir (path): the folder holding ``manifest.yaml`` and the table folders.
        backend: a :mod:`torchrl_fusion.backends` backend (default: :class:`~torchrl_fusion.backends.LocalBackend`).
        log (callable): progress messages.

    Returns the results by table folder and run name.

    Examples:
        >>> from torchrl_fusion.backends import RayBackend
        >>> reproduce(["grid_table2"], backend=RayBackend(num_cpus=2))  # doctest: +SKIP
    """
    with configs_loaded_once():
        return _reproduce(only, train, evaluate_runs, overrides, results_dir, backend, log)


def _reproduce(only, train, evaluate_runs, overrides, results_dir, backend, log) -> dict:
    results_dir = Path(results_dir)
    backend = backend or LocalBackend()
    manifest_path = results_dir / "manifest.yaml"
    if not manifest_path.exists():
        raise FileNotFoundError(f"no manifest at {manifest_path}.")
    manifest = yaml.safe_load(manifest_path.read_text())
    folders = manifest["tables"]
    selected: dict[str, set[str] | None] = {folder: None for folder in folders}  # None: every run of the folder
    folders = folders + list(manifest.get("pending") or [])  # configured, not trained yet: only by name
    if only:
        selected = {}
        for item in only:  # "folder" or "folder/run"
            folder, _, run_name = item.partition("/")
            if folder not in folders:
                raise ConfigError(f"unknown tables [{folder!r}]; {manifest_path} lists {folders}.")
            if run_name:
                if selected.get(folder, set()) is not None:
                    selected.setdefault(folder, set()).add(run_name)
            else:
                selected[folder] = None
        selected = {folder: selected[folder] for folder in folders if folder in selected}
    tables, items = {}, []
    for folder, run_names in selected.items():
        table = yaml.safe_load((results_dir / folder / "reproduce.yaml").read_text())
        table["folder"] = folder
        table["runs"] = expand_sweeps(table)
        known = [spec["name"] for spec in table["runs"]]
        if run_names and not run_names <= set(known):
            raise ValueError(f"{folder} has no runs {sorted(run_names - set(known))}; it has {known}.")
        tables[folder] = table
        for spec in table["runs"]:
            config, cite = run_config(results_dir, folder, spec, overrides)
            chosen = run_names is None or spec["name"] in run_names
            name = f"{folder}/{spec['name']}"
            items.append(
                {"folder": folder, "name": name, "spec": spec, "config": config, "cite": cite, "chosen": chosen}
            )
    log(f"[reproduce] {len(items)} runs on {backend.describe()}")
    if train:
        units = _training_units(items)
        resumed = {unit.key: _resumes(*unit.args) for unit in units}  # before the units change what is on disk
        for unit, seconds in backend.run(units, desc="train"):
            stage, config = unit.args
            log(f"[{unit.key}] {seconds:.0f} s")
            RunDirectory(config)  # the run dir exists from here on
            _record_timing(Path(config["run"]["dir"]), stage, seconds, resumed[unit.key])
    everything = {}
    to_evaluate = [i for i in items if i["chosen"] and evaluate_runs and i["spec"].get("evaluate", True)]
    if to_evaluate:
        with contextlib.ExitStack() as locks:  # each run's evaluate lock, held until its results are written
            for item in to_evaluate:
                locks.enter_context(RunDirectory(item["config"]).lock("evaluate"))
            log(f"[reproduce] evaluating {len(to_evaluate)} runs")
            plans = [EvaluationPlan(item["config"], name=item["name"]) for item in to_evaluate]
            for item, evaluated in zip(to_evaluate, run_plans(plans, backend)):
                everything.setdefault(item["folder"], {})[item["spec"]["name"]] = evaluated["results"]
    for folder, table in tables.items():
        rendered = []
        for item in (i for i in items if i["folder"] == folder):
            spec, config, run_dir = item["spec"], item["config"], Path(item["config"]["run"]["dir"])
            saved = run_dir / "evaluation" / "results.json"
            if not spec.get("evaluate", True) or not saved.exists():
                continue
            evaluated = json.loads(saved.read_text())
            evaluated, borrowed = _with_borrowed_baselines(results_dir, folder, table, spec, evaluated, config)
            rendered.append(
                {
                    "name": spec["name"],
                    "label": spec.get("label", spec["name"]),
                    "config": config,
                    "results": evaluated["results"],
                    "evaluated": evaluated,
                    "borrowed": borrowed,
                    "baselines_from": spec.get("baselines_from"),
                    "paper": spec.get("paper"),
                    "seconds": evaluated.get("seconds", float("nan")),
                    "fusion": evaluated.get("fusion"),
                    "fusion_sources": evaluated.get("fusion_sources"),
                    "config_path": item["cite"],
                    "training": ", ".join(
                        filter(None, (_training_summary(Path(p)) for p in [*config["run"].get("inherit", []), run_dir]))
                    ),
                }
            )
        if rendered:
            (results_dir / folder / "README.md").write_text(render_table(table, rendered))
            log(f"[{folder}] wrote {results_dir / folder / 'README.md'}")
    (results_dir / "SUMMARY.md").write_text(render_summary(results_dir))
    (results_dir / "CALIBRATION.md").write_text(render_calibration(results_dir))
    write_checkpoint_manifest(results_dir)
    return everything
