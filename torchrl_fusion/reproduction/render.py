"""The reproduction's markdown: each table's ``README.md`` (ours beside the paper's), ``results/SUMMARY.md`` and
``results/CALIBRATION.md``."""

from __future__ import annotations

import json
from pathlib import Path

import yaml

from torchrl_fusion.pipeline.factories import registration
from torchrl_fusion.pipeline.fusion_settings import FusionSettings
from torchrl_fusion.pipeline.reporting import fusion_line, metric_directions, shown_in_mode, table_columns
from torchrl_fusion.pipeline.verdicts import adherence_difference, target_verdict
from torchrl_fusion.pipeline.wishes import wish_name
from torchrl_fusion.reproduction.baselines import _stale_text, _with_borrowed_baselines
from torchrl_fusion.reproduction.manifest import RESULTS_DIR, expand_sweeps, run_config

__all__ = ["paper_criteria", "render_calibration", "render_summary", "render_table"]


def _mean(results: dict, method: str, metric: str) -> float:
    return results[method][metric]["mean"]


def _adherence_metrics(config: dict) -> list[str]:
    """The wish's own adherence columns (the metrics tied to ``intent.mode``), without this project's own metrics."""
    name = wish_name(config)
    return sorted(m.name for m in registration(config).metrics if m.wishes and name in m.wishes and not m.own)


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


def _wish_text(wish) -> str:
    if isinstance(wish, list):
        return " ".join(
            f"{t['weight']:+g}·[{t['signal']}"
            + (f" > {t['above']:g}" if t.get("above") is not None else "")
            + (f" < {t['below']:g}" if t.get("below") is not None else "")
            + "]"
            for t in wish
        )
    return str(wish)


def _cell(stats: dict | None) -> str:
    return "--" if stats is None else f"{stats['mean']:.3f} ± {stats['std']:.3f}"


def render_table(table: dict, runs: list[dict]) -> str:
    """The table folder's ``README.md``: one block per run, each method's metrics as ours | paper, with the marks."""
    out = [f"# {table['title']}", "", table.get("description", "").strip(), ""]
    out += [
        "Regenerate (evaluation only, from the committed checkpoints):",
        "",
        f"    .venv/bin/python recipes/reproduce.py 'reproduce.only=[{table['folder']}]'",
        "",
        "Retrain what is missing, then evaluate: add `reproduce.train=true` (deletes nothing; delete a run's checkpoints to "
        "retrain it).",
        "",
    ]
    out += [
        "Marks (the paper's criteria): **T** task score within 15 % of the best method's; **H** adherence within",
        "15 % of the best-adhering baseline (lower-is-better metrics: within 15 % of the DQN → best range).",
        "",
    ]
    for run in runs:
        config, results, paper = run["config"], run["results"], run.get("paper") or {}
        columns = table_columns(config)
        marks = paper_criteria(config, results) if len(results) > 1 else {m: set() for m in results}
        evaluate_cfg = config["evaluate"]
        out += [f"## {run['label']}", ""]
        header = ["Method"] + [f"{name.replace('_', ' ')} {'↑' if up else '↓'} | paper" for name, up in columns]
        out += ["| " + " | ".join(header) + " |", "|" + "---|" * (1 + 2 * len(columns))]
        for method, values in results.items():
            cells = [f"{method} ¹" if method in run.get("borrowed", ()) else method]
            for name, _ in columns:
                mark = ("T" if name == "score" and "task" in marks[method] else "") + (
                    "H" if f"adherence:{name}" in marks[method] else ""
                )
                shown = name in values and shown_in_mode(config, name)
                ours = _cell(values[name]) if shown else "--"
                cells.append(f"{ours} **{mark}**" if mark and shown else ours)
                cells.append(paper.get(method, {}).get(name, "--"))
            out.append("| " + " | ".join(cells) + " |")
        out.append("")
        # The values evaluated (calibrated ones included); an evaluation recorded before intent_values and budget
        # existed ran on the trained model's values without a budget, whatever today's defaults say.
        fusion = {**config["fusion"], "intent_values": "rudder", "budget": None, **(run.get("fusion") or {})}
        resolved = {**config, "fusion": fusion}
        out.append(
            f"Scale: {evaluate_cfg['seeds']} seeds × {evaluate_cfg['episodes']} episodes (seeds {evaluate_cfg['seed']}…"
            f"{evaluate_cfg['seed'] + evaluate_cfg['seeds'] - 1}); {fusion_line(fusion, run.get('fusion_sources'))}"
            + (
                f", static T_ψ = {FusionSettings.from_config(resolved).static_temperature:.4g}"
                if "static" in results
                else ""
            )
            + "; "
            f"intent: {config['intent']['mode']}, {config['intent']['feedback']} feedback"
            + (f", wish {_wish_text(config['intent']['wish'])}" if config["intent"]["wish"] else "")
            + (f"; MORL α = {config['morl']['alpha']}" if "morl" in results else "")
            + "."
        )
        out.append(
            f"Config: {run['config_path']}; evaluation {run['seconds']:.0f} s on this machine."
            + (f" Training: {run['training']}." if run.get("training") else "")
        )
        for source in dict.fromkeys(run.get("borrowed", {}).values()):
            methods = [m for m, s in run["borrowed"].items() if s == source]
            why = (
                "the same checkpoints and seeds, and they do not read the fusion settings"
                if source == run.get("baselines_from")
                else "the same task checkpoint, env and seeds, and DQN reads nothing else"
            )
            out.append(
                f'¹ {", ".join(methods)} from the run "{source}": {why}, so they would replay the same episodes.'
            )
        stale = (run.get("evaluated") or {}).get("stale")
        check = None if stale else target_verdict(config, run.get("evaluated") or {"results": results})
        if stale:
            out += [
                "",
                f"**Stale**: {_stale_text(stale)}; these rows describe the earlier checkpoints and get no verdict. "
                f"Re-evaluate: `.venv/bin/python recipes/reproduce.py 'reproduce.only=[{table['folder']}/{run['name']}]'`.",
            ]
        if check:
            out += [
                "",
                f"Target for dynamic fusion (this project's, beyond the paper), per seed with 95 % intervals over the "
                f"{check['seeds']} seeds:",
                "",
            ]
            out += [f"- {part}" for part in [check["score"], *check["adherence"]]] + [f"- target {check['verdict']}"]
        out.append("")
    return "\n".join(out).rstrip() + "\n"


def render_summary(results_dir: str | Path = RESULTS_DIR) -> str:
    """``SUMMARY.md``: per run, what the fused policy (dynamic, else the run's methods) achieved, next to the paper's
    numbers, the paper's criteria for it and this project's target. Read from every run's ``evaluation/results.json``."""
    results_dir = Path(results_dir)
    manifest = yaml.safe_load((results_dir / "manifest.yaml").read_text())
    lines = [
        "# Summary of the reproduced tables",
        "",
        "Generated by `recipes/reproduce.py` from every run's `evaluation/results.json`; each table's README has the",
        "full rows. Per run: the dynamic-fusion row (or the run's only method), ours (paper); the paper's marks",
        "for it (T task score within 15 % of the best, H adherence within 15 % of the best-adhering baseline);",
        "this project's target (dynamic keeps ≥ 95 % of DQN's score and closes ≥ 90 % of the adherence gap), each",
        "measured per seed (the methods share their seeds) as mean [95 % t-interval over seeds]. The verdict is **met**",
        "when every interval clears its target, **missed** when one lies below it, **open** otherwise: a small sample",
        "gives no verdict. Rows without an adherence baseline (DQN and dynamic only) show dynamic's gain over DQN.",
        "",
        "| Table | Run | Method | Ours (paper) | Marks | Seeds × episodes | Target: verdict and measures |",
        "|---|---|---|---|---|---|---|",
    ]
    for folder in manifest["tables"]:
        table = yaml.safe_load((results_dir / folder / "reproduce.yaml").read_text())
        for spec in expand_sweeps(table):
            if not spec.get("evaluate", True):
                continue
            config, _ = run_config(results_dir, folder, spec)
            path = Path(config["run"]["dir"]) / "evaluation" / "results.json"
            if not path.exists():
                lines.append(f"| {folder} | {spec.get('label', spec['name'])} | — | not evaluated yet | | | |")
                continue
            evaluated, _ = _with_borrowed_baselines(
                results_dir, folder, table, spec, json.loads(path.read_text()), config
            )
            results = evaluated["results"]
            method = "dynamic" if "dynamic" in results else next(iter(results))
            paper = (spec.get("paper") or {}).get(method, {})
            tied = {m.name for m in registration(config).metrics if m.wishes and wish_name(config) in m.wishes}
            names = [n for n, _ in table_columns(config) if n == "score" or n in tied]
            cells = "; ".join(
                f"{n.replace('_', ' ')} {results[method][n]['mean']:.3f}"
                + (f" ({paper[n].split(' ±')[0]})" if n in paper else "")
                for n in names
            )
            marks = paper_criteria(config, results)[method] if len(results) > 1 else set()
            mark = ("T" if "task" in marks else "") + ("H" if any(m.startswith("adherence") for m in marks) else "")
            check = None if evaluated["stale"] else target_verdict(config, evaluated)
            scale = evaluated.get("scale", "").replace(" seeds × ", " × ").replace(" episodes", "")
            target = (
                f"**stale**: {_stale_text(evaluated['stale'])}"
                if evaluated["stale"]
                else "—"
                if check is None
                else f"**{check['verdict']}**: "
                + "; ".join(part.rsplit(" — ", 1)[0] for part in [check["score"], *check["adherence"]])
            )
            lines.append(
                f"| {folder} | {spec.get('label', spec['name'])} | {method} | {cells} | {mark or '—'} | {scale} | {target} |"
            )
    return "\n".join(lines) + "\n"


def _settings_source(sources: dict | None) -> str:
    """``hand-tuned`` (every setting given), ``calibrated``, ``paper's`` or ``partly calibrated``, from ``fusion_sources``."""
    kinds = set((sources or {}).values()) or {"explicit"}  # evaluated before calibration existed: all given
    return {
        frozenset({"explicit"}): "hand-tuned",
        frozenset({"calibrated"}): "calibrated",
        frozenset({"paper"}): "paper's",
    }.get(frozenset(kinds), "partly calibrated")


def render_calibration(results_dir: str | Path = RESULTS_DIR) -> str:
    """``CALIBRATION.md``: every row that has a calibrated twin (a run with ``baselines_from``), hand-tuned against
    calibrated, with retention and gap closed (95 % intervals over seeds) and a verdict only where the sample supports it."""
    results_dir = Path(results_dir)
    manifest = yaml.safe_load((results_dir / "manifest.yaml").read_text())
    lines = [
        "# Calibrated against hand-tuned fusion settings, row by row",
        "",
        "Generated by `recipes/reproduce.py` from the runs' `evaluation/results.json`. Retention = dynamic's score ÷ DQN's;",
        "gap closed = dynamic's adherence gain over DQN ÷ the best-adhering baseline's (RUDDER or MORL); both per seed",
        "(the methods share their seeds), mean [95 % t-interval over seeds]. Targets: retention ≥ 0.95 (or the",
        "registration's absolute score floor) and gap closed ≥ 0.90 (or its adherence floor). A verdict is **met** when the",
        "interval's lower end clears the target, **missed** when its upper end does not, **open** otherwise.",
        "A calibrated row says how its setting was chosen from the stored episodes (`fusion.calibration.select`):",
        "*predicted* — the predicted front's most wish-following candidate whose predicted retention keeps the 0.95",
        "budget at its interval's lower end; *predicted: none within budget, the rules'* — no candidate did, so the",
        "rules' own setting; *rules* — the rules' own setting, not predicted.",
        "",
        "| Table / row | Fusion settings | Seeds × episodes | Score: retention (target) | Adherence (target) | Verdict |",
        "|---|---|---|---|---|---|",
    ]
    counts, pairs = {}, []
    for folder in manifest["tables"]:
        table = yaml.safe_load((results_dir / folder / "reproduce.yaml").read_text())
        runs = expand_sweeps(table)
        for spec in runs:
            if not spec.get("baselines_from"):
                continue
            pair = {}
            for run_spec in (next(r for r in runs if r["name"] == spec["baselines_from"]), spec):
                config, _ = run_config(results_dir, folder, run_spec)
                path = Path(config["run"]["dir"]) / "evaluation" / "results.json"
                if not path.exists():
                    lines.append(f"| {folder}/{run_spec['name']} | — | — | not evaluated yet | | |")
                    continue
                evaluated, _ = _with_borrowed_baselines(
                    results_dir, folder, table, run_spec, json.loads(path.read_text()), config
                )
                variant = _settings_source(evaluated.get("fusion_sources"))
                if variant == "calibrated":
                    variant += f" ({_selection(evaluated)})"
                if evaluated["stale"]:
                    lines.append(
                        f"| {folder}/{run_spec['name']} | {variant} | — | {_stale_text(evaluated['stale'])} | | stale |"
                    )
                    continue
                check = target_verdict(config, evaluated)
                if check is None:
                    lines.append(f"| {folder}/{run_spec['name']} | {variant} | — | no DQN and dynamic rows | | |")
                    continue
                score_cell, verdict = check["score"].rsplit(" — ", 1)[0], check["verdict"]
                adherence = [part.rsplit(" — ", 1)[0] for part in check["adherence"]]
                counts.setdefault(variant.split(" (")[0], {"met": 0, "open": 0, "missed": 0})[verdict] += 1
                pair[run_spec is spec] = (config, evaluated)
                fusion = evaluated.get("fusion") or config["fusion"]
                settings = ", ".join(f"{k} {fusion[k]:.3g}" for k in ("t_task", "t_min", "t_max", "eta", "slope"))
                scale = evaluated.get("scale", "").replace(" seeds × ", " × ").replace(" episodes", "")
                lines.append(
                    f"| {folder}/{spec['baselines_from']} | {variant}: {settings} | {scale} | {score_cell} | "
                    f"{'; '.join(adherence) or '—'} | {verdict} |"
                )
            if len(pair) == 2:
                pairs.append((f"{folder}/{spec['baselines_from']}", pair[True][0], pair[False][1], pair[True][1]))
    lines += [
        "",
        "Rows per verdict: "
        + "; ".join(
            f"{variant} {c['met']} met, {c['open']} open, {c['missed']} missed" for variant, c in counts.items()
        )
        + ".",
        *_pair_lines(pairs),
    ]
    return "\n".join(lines) + "\n"


def _selection(evaluated: dict) -> str:
    """How a calibrated row's settings were chosen: ``predicted`` (within the budget or not) or ``rules``, and the
    intent values the front chose where they are not the trained model's (``fusion.intent_values: auto``).

    Examples:
        >>> _selection({"calibration": {"selection": {"select": "predicted", "within_budget": True}}})
        'predicted'
        >>> _selection({"calibration": {"intent_values": "task_continuation",
        ...                             "selection": {"select": "predicted", "within_budget": True}}})
        'predicted, on the task_continuation intent values'
    """
    calibration = evaluated.get("calibration") or {}
    selection = calibration.get("selection")
    if not selection or selection.get("select") != "predicted":
        return "rules"
    how = "predicted" if selection.get("within_budget") else "predicted: none within budget, the rules'"
    values = calibration.get("intent_values", "rudder")
    return how if values == "rudder" else f"{how}, on the {values} intent values"


def _pair_lines(pairs: list) -> list[str]:
    """Calibrated against hand-tuned adherence, pair by pair: dynamic's per-seed difference in the wish's direction."""
    if not pairs:
        return []
    lines = [
        "",
        "## Does the calibrated row follow the wish as well as the hand-tuned one?",
        "",
        "Calibrated − hand-tuned adherence of dynamic fusion, per seed in the wish's direction (positive: the calibrated",
        "setting follows the wish more), mean [95 % t-interval over the seeds both evaluated]. **At least as well**: the",
        "mean is ≥ 0 in every adherence column; **less**: an interval lies below 0.",
        "",
        "| Table / row | Adherence: calibrated − hand-tuned | Verdict |",
        "|---|---|---|",
    ]
    at_least = less = 0
    for name, config, hand, calibrated in pairs:
        differences = adherence_difference(config, hand, calibrated)
        if not differences:
            lines.append(f"| {name} | no common seeds or adherence columns | — |")
            continue
        cells = "; ".join(f"{m} {v:+.3f} [{lo:+.3f}, {hi:+.3f}]" for m, (v, lo, hi) in differences.items())
        as_well = all(v >= 0 for v, _, _ in differences.values())
        worse = any(hi == hi and hi < 0 for _, _, hi in differences.values())
        at_least += as_well
        less += worse
        lines.append(
            f"| {name} | {cells} | {'at least as well' if as_well else 'less'}{' (interval below 0)' if worse else ''} |"
        )
    lines += [
        "",
        f"Calibrated at least as well as hand-tuned in {at_least} of {len(pairs)} pairs; clearly less in {less}.",
    ]
    return lines


def _training_summary(run_dir: Path) -> str:
    path = run_dir / "timings.json"
    if not path.exists():
        return ""
    timings = json.loads(path.read_text())
    return ", ".join(f"{stage} {seconds:.0f} s" for stage, seconds in timings.items())
