"""The paper's tables, reproduced: ``results/<table>/reproduce.yaml`` → trained runs, evaluations, ``README.md``.

A table folder holds a ``reproduce.yaml`` (title, the paper's numbers, its runs) and one config per run,
``<run>.yaml``, whose ``run.dir`` is ``results/<table>/<run>``. ``results/manifest.yaml`` lists the folders in the
order they must be trained (task policies first) under ``tables``; folders under ``pending`` are configured but
not trained yet and run only when named with ``only``. Runs share a task policy or an intent model through
``run.inherit``, so every checkpoint is trained once.

``reproduce(train=False)`` evaluates every run from its committed checkpoints and rewrites each table's
``README.md`` (ours next to the paper's, the paper's 15 % criteria, and this project's target for dynamic
fusion). ``train=True`` first trains the stages a run lists under ``train`` whose checkpoint it does not
hold yet (``task`` resumes or skips on its own).
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import yaml

from torchrl_fusion.pipeline.config import load_config
from torchrl_fusion.pipeline.evaluation import evaluate, metric_directions, shown_in_mode, static_temperature, table_columns
from torchrl_fusion.pipeline.factories import registration
from torchrl_fusion.pipeline.intent import train_intent, train_vae
from torchrl_fusion.pipeline.morl import train_morl
from torchrl_fusion.pipeline.run import RunDirectory
from torchrl_fusion.pipeline.task import train_task

__all__ = ["RESULTS_DIR", "reproduce", "render_table", "render_summary", "target_check", "paper_criteria"]

RESULTS_DIR = Path(__file__).resolve().parents[2] / "results"
STAGES = {"task": train_task, "vae": train_vae, "intent": train_intent, "morl": train_morl}

def _mean(results: dict, method: str, metric: str) -> float:
    return results[method][metric]["mean"]


def _adherence_metrics(config: dict) -> list[str]:
    """The wish's own adherence columns (the metrics tied to ``intent.mode``), without this project's own metrics."""
    mode = config["intent"]["mode"]
    return sorted(m.name for m in registration(config).metrics if m.wishes and mode in m.wishes and not m.own)


def paper_criteria(config: dict, results: dict) -> dict[str, set[str]]:
    """The paper's marks, per method: ``"task"`` — score within 15 % of the best method's; ``"adherence:<m>"`` —
    metric ``m`` within 15 % of the best-adhering *baseline* (every method but dynamic): ``≥ 0.85·best`` when higher
    is better, ``≤ best + 0.15·(DQN − best)`` when lower is better (the paper marks 0.19 against RUDDER's 0.00
    in Highway avoidance, so a pure ratio cannot be what it used)."""
    directions = metric_directions(config)
    marks = {method: set() for method in results}
    best_score = max(_mean(results, m, "score") for m in results)
    baselines = [m for m in results if m != "dynamic"] or list(results)
    for method in results:
        if _mean(results, method, "score") >= 0.85 * best_score - 1e-9:
            marks[method].add("task")
    for metric in _adherence_metrics(config):  # the mode's adherence columns the paper marks red
        if metric not in directions or metric not in next(iter(results.values())):
            continue
        up = directions[metric]
        values = {m: _mean(results, m, metric) for m in results}
        best = (max if up else min)(values[m] for m in baselines)
        reference = values.get("dqn", best)
        for method, value in values.items():
            ok = value >= 0.85 * best - 1e-9 if up else value <= best + 0.15 * abs(reference - best) + 1e-9
            if ok:
                marks[method].add(f"adherence:{metric}")
    return marks


def target_check(config: dict, results: dict) -> list[str] | None:
    """This project's target for the ``dynamic`` row (the registration's ``targets`` for the wish), as readable lines
    ending in met/missed; None when the run has no DQN and dynamic rows, or no adherence baseline to measure a gap
    against."""
    target = registration(config).targets.get(config["intent"]["mode"])
    if target is None or "dynamic" not in results or "dqn" not in results:
        return None
    directions = metric_directions(config)
    baselines = [m for m in results if m not in ("dqn", "dynamic")]
    lines, met = [], True
    dqn_score, dyn_score = _mean(results, "dqn", "score"), _mean(results, "dynamic", "score")
    if "score_at_least" in target:
        ok = dyn_score >= target["score_at_least"]
        lines.append(f"score {dyn_score:.3f} (target ≥ {target['score_at_least']}) — {'met' if ok else 'missed'}")
    else:
        ratio = dyn_score / dqn_score if dqn_score else float("nan")
        ok = ratio >= target["score_ratio"]
        lines.append(f"score {dyn_score:.3f} = {100 * ratio:.1f} % of DQN's {dqn_score:.3f} (target ≥ {100 * target['score_ratio']:.0f} %) — {'met' if ok else 'missed'}")
    met &= ok
    for metric, rule in target["adherence"].items():
        value = _mean(results, "dynamic", metric)
        if "at_least" in rule:
            ok = value >= rule["at_least"]
            lines.append(f"{metric} {value:.3f} (target ≥ {rule['at_least']}) — {'met' if ok else 'missed'}")
        else:
            if not baselines:  # e.g. the conflict and binary tables (DQN and dynamic only): no gap to measure
                return None
            up = directions[metric]
            best_method = (max if up else min)(baselines, key=lambda m: _mean(results, m, metric))
            best, dqn = _mean(results, best_method, metric), _mean(results, "dqn", metric)
            if (best - dqn) * (1 if up else -1) <= 0:  # DQN adheres as well as every baseline: no gap to close
                ok = (value - dqn) * (1 if up else -1) >= 0
                lines.append(f"{metric} {value:.3f}: no gap to close (DQN {dqn:.3f}, best baseline {best_method} {best:.3f}); "
                             f"dynamic {'matches' if ok else 'falls behind'} DQN — {'met' if ok else 'missed'}")
            else:
                closed = (value - dqn) / (best - dqn)
                ok = closed >= rule["gap"]
                lines.append(f"{metric} {value:.3f}: closes {100 * closed:.1f} % of the gap DQN {dqn:.3f} → {best_method} {best:.3f} "
                             f"(target ≥ {100 * rule['gap']:.0f} %) — {'met' if ok else 'missed'}")
        met &= ok
    lines.append("target " + ("met" if met else "missed"))
    return lines


def _wish_text(wish) -> str:
    if isinstance(wish, list):
        return " ".join(f"{t['weight']:+g}·[{t['signal']}" + (f" > {t['above']:g}" if t.get("above") is not None else "")
                        + (f" < {t['below']:g}" if t.get("below") is not None else "") + "]" for t in wish)
    return str(wish)


def _cell(stats: dict | None) -> str:
    return "--" if stats is None else f"{stats['mean']:.3f} ± {stats['std']:.3f}"


def render_table(table: dict, runs: list[dict]) -> str:
    """The table folder's ``README.md``: one block per run, each method's metrics as ours | paper, with the marks."""
    out = [f"# {table['title']}", "", table.get("description", "").strip(), ""]
    out += ["Regenerate (evaluation only, from the committed checkpoints):", "",
            f"    .venv/bin/python recipes/reproduce.py --only {table['folder']}", "",
            "Retrain what is missing, then evaluate: add `--train` (deletes nothing; delete a run's checkpoints to retrain it).", ""]
    out += ["Marks (the paper's criteria): **T** task score within 15 % of the best method's; **H** adherence within",
            "15 % of the best-adhering baseline (lower-is-better metrics: within 15 % of the DQN → best range).", ""]
    for run in runs:
        config, results, paper = run["config"], run["results"], run.get("paper") or {}
        columns = table_columns(config)
        marks = paper_criteria(config, results) if len(results) > 1 else {m: set() for m in results}
        evaluate_cfg = config["evaluate"]
        out += [f"## {run['label']}", ""]
        header = ["Method"] + [f"{name.replace('_', ' ')} {'↑' if up else '↓'} | paper" for name, up in columns]
        out += ["| " + " | ".join(header) + " |", "|" + "---|" * (1 + 2 * len(columns))]
        for method, values in results.items():
            cells = [method]
            for name, _ in columns:
                mark = ("T" if name == "score" and "task" in marks[method] else "") + ("H" if f"adherence:{name}" in marks[method] else "")
                shown = name in values and shown_in_mode(config, name)
                ours = _cell(values[name]) if shown else "--"
                cells.append(f"{ours} **{mark}**" if mark and shown else ours)
                cells.append(paper.get(method, {}).get(name, "--"))
            out.append("| " + " | ".join(cells) + " |")
        out.append("")
        fusion = config["fusion"]
        out.append(f"Scale: {evaluate_cfg['seeds']} seeds × {evaluate_cfg['episodes']} episodes (seeds {evaluate_cfg['seed']}…"
                   f"{evaluate_cfg['seed'] + evaluate_cfg['seeds'] - 1}); T_φ = {fusion['t_task']}, T_min = {fusion['t_min']}, "
                   f"T_max = {fusion['t_max']}, η = {fusion['eta']}, static T_ψ = {static_temperature(config)}; "
                   f"intent: {config['intent']['mode']}, {config['intent']['feedback']} feedback"
                   + (f", wish {_wish_text(config['intent']['wish'])}" if config["intent"]["wish"] else "")
                   + (f"; MORL α = {config['morl']['alpha']}" if "morl" in results else "") + ".")
        out.append(f"Config: `{run['config_path']}`; evaluation {run['seconds']:.0f} s on this machine."
                   + (f" Training: {run['training']}." if run.get("training") else ""))
        check = target_check(config, results)
        if check:
            out += ["", "Target for dynamic fusion (this project's, beyond the paper):", ""] + [f"- {line}" for line in check]
        out.append("")
    return "\n".join(out).rstrip() + "\n"


def render_summary(results_dir: str | Path = RESULTS_DIR) -> str:
    """``SUMMARY.md``: per run, what the fused policy (dynamic, else the run's methods) achieved, next to the paper's
    numbers, the paper's criteria for it and this project's target. Read from every run's ``evaluation/results.json``."""
    results_dir = Path(results_dir)
    manifest = yaml.safe_load((results_dir / "manifest.yaml").read_text())
    lines = ["# Summary of the reproduced tables", "",
             "Generated by `recipes/reproduce.py` from every run's `evaluation/results.json`; each table's README has the",
             "full rows. Per run: the dynamic-fusion row (or the run's only method), ours (paper); the paper's marks",
             "for it (T task score within 15 % of the best, H adherence within 15 % of the best-adhering baseline);",
             "this project's target (dynamic keeps ≥ 95 % of DQN's score and closes ≥ 90 % of the adherence gap).", "",
             "| Table | Run | Method | Ours (paper) | Marks | Target |", "|---|---|---|---|---|---|"]
    for folder in manifest["tables"]:
        table = yaml.safe_load((results_dir / folder / "reproduce.yaml").read_text())
        for spec in table["runs"]:
            if not spec.get("evaluate", True):
                continue
            config = load_config(results_dir / folder / f"{spec['name']}.yaml")
            path = Path(config["run"]["dir"]) / "evaluation" / "results.json"
            if not path.exists():
                lines.append(f"| {folder} | {spec.get('label', spec['name'])} | — | not evaluated yet | | |")
                continue
            results = json.loads(path.read_text())["results"]
            method = "dynamic" if "dynamic" in results else next(iter(results))
            paper = (spec.get("paper") or {}).get(method, {})
            tied = {m.name for m in registration(config).metrics if m.wishes and config["intent"]["mode"] in m.wishes}
            names = [n for n, _ in table_columns(config) if n == "score" or n in tied]
            cells = "; ".join(f"{n.replace('_', ' ')} {results[method][n]['mean']:.3f}"
                              + (f" ({paper[n].split(' ±')[0]})" if n in paper else "") for n in names)
            marks = paper_criteria(config, results)[method] if len(results) > 1 else set()
            mark = ("T" if "task" in marks else "") + ("H" if any(m.startswith("adherence") for m in marks) else "")
            check = target_check(config, results)
            target = "—" if check is None else check[-1].replace("target ", "")
            lines.append(f"| {folder} | {spec.get('label', spec['name'])} | {method} | {cells} | {mark or '—'} | {target} |")
    return "\n".join(lines) + "\n"


def _training_summary(run_dir: Path) -> str:
    path = run_dir / "timings.json"
    if not path.exists():
        return ""
    timings = json.loads(path.read_text())
    return ", ".join(f"{stage} {seconds:.0f} s" for stage, seconds in timings.items())


def reproduce(only: list[str] | None = None, train: bool = False, evaluate_runs: bool = True,
              overrides: list[str] = (), results_dir: str | Path = RESULTS_DIR, log=print) -> dict:
    """Evaluates (and with ``train=True`` first trains) every run of ``<results_dir>/manifest.yaml``'s tables.

    The configs' ``run.dir`` and ``run.inherit`` paths are relative to the working directory (the repository
    root for the committed ``results/``).

    Args:
        only (list of str, optional): table folders (``"grid_table2"``) or single runs (``"grid_table2/avoidance"``)
            to process; a folder's other runs keep their last evaluation in its table.
        train (bool): train the stages each run lists under ``train`` that it has no checkpoint for.
        evaluate_runs (bool): evaluate the runs (``False``: only rewrite the tables from their last evaluation).
        overrides (list of str): ``section.key=value`` applied to every run's config, e.g. a larger scale
            (``evaluate.seeds=10``, ``evaluate.episodes=300``) or more collector workers (``env.num_workers=8``).
        results_dir (path): the folder holding ``manifest.yaml`` and the table folders.
        log (callable): progress messages.

    Returns the results by table folder and run name.

    Examples:
        >>> reproduce(["grid_table2"])  # doctest: +SKIP
    """
    results_dir = Path(results_dir)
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
                raise ValueError(f"unknown tables [{folder!r}]; {manifest_path} lists {folders}.")
            if run_name:
                if selected.get(folder, set()) is not None:
                    selected.setdefault(folder, set()).add(run_name)
            else:
                selected[folder] = None
        selected = {folder: selected[folder] for folder in folders if folder in selected}
    everything = {}
    for folder, run_names in selected.items():
        table = yaml.safe_load((results_dir / folder / "reproduce.yaml").read_text())
        table["folder"] = folder
        known = [spec["name"] for spec in table["runs"]]
        if run_names and not run_names <= set(known):
            raise ValueError(f"{folder} has no runs {sorted(run_names - set(known))}; it has {known}.")
        rendered = []
        for spec in table["runs"]:
            config_path = results_dir / folder / f"{spec['name']}.yaml"
            config = load_config(config_path, overrides)
            run_dir = Path(config["run"]["dir"])
            chosen = run_names is None or spec["name"] in run_names
            if train and chosen:
                timings_path = run_dir / "timings.json"
                for stage in spec.get("train", []):
                    if stage != "task" and (run_dir / "checkpoints" / f"{stage}.pt").exists():
                        continue
                    log(f"[{folder}/{spec['name']}] training {stage}")
                    start = time.perf_counter()
                    STAGES[stage](config)
                    RunDirectory(config)  # the run dir exists from here on
                    timings = json.loads(timings_path.read_text()) if timings_path.exists() else {}
                    timings[stage] = timings.get(stage, 0.0) + time.perf_counter() - start
                    timings_path.write_text(json.dumps(timings, indent=2))
            if not spec.get("evaluate", True):
                continue
            saved = run_dir / "evaluation" / "results.json"
            if chosen and evaluate_runs:
                log(f"[{folder}/{spec['name']}] evaluating {config['evaluate']['methods']}")
                results = evaluate(config)["results"]
                everything.setdefault(folder, {})[spec["name"]] = results
            elif saved.exists():  # not selected: its table rows come from its last evaluation
                results = json.loads(saved.read_text())["results"]
            else:
                continue
            rendered.append({"label": spec.get("label", spec["name"]), "config": config, "results": results,
                             "paper": spec.get("paper"), "seconds": json.loads(saved.read_text()).get("seconds", float("nan")),
                             "config_path": f"{results_dir.name}/{folder}/{spec['name']}.yaml",
                             "training": ", ".join(filter(None, (_training_summary(Path(p)) for p in
                                                                 [*config["run"].get("inherit", []), run_dir])))})
        if rendered:
            (results_dir / folder / "README.md").write_text(render_table(table, rendered))
            log(f"[{folder}] wrote {results_dir / folder / 'README.md'}")
    (results_dir / "SUMMARY.md").write_text(render_summary(results_dir))
    return everything
