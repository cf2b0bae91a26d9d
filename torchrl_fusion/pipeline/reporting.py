"""What an evaluation reports: the metrics of each episode and their directions, the table's columns, the markdown
table, the fusion line and the plots."""

from __future__ import annotations

import torch
from matplotlib.figure import Figure  # no pyplot: no backend or global figure state
from tensordict import TensorDictBase

from torchrl_fusion.calibration import RULES_CHOSEN_ON
from torchrl_fusion.pipeline.config import ConfigError
from torchrl_fusion.pipeline.factories import registration
from torchrl_fusion.pipeline.wishes import make_wish, measures_wish_score, wish_name

__all__ = [
    "WISH_SCORE",
    "episode_metrics",
    "fusion_line",
    "markdown_table",
    "metric_directions",
    "shown_in_mode",
    "table_columns",
    "wish_label",
]


WISH_SCORE = "wish_score"
"""The metric an evaluation adds when the wish has no adherence metric of its own (
:func:`~torchrl_fusion.pipeline.wishes.measures_wish_score`): the wish's own score of each evaluated episode, as the simulated user would give it
without noise (↑)."""


def shown_in_mode(config: dict, name: str) -> bool:
    """Whether metric ``name`` belongs in the table of ``config``'s wish (a metric of another wish shows as "--")."""
    if name == WISH_SCORE:
        return True
    wishes = registration(config).metric(name).wishes
    return wishes is None or wish_name(config) in wishes


def wish_label(config: dict) -> str:
    """How a table names the wish: ``"preference mode"`` for a wish the registration names (``intent.mode``),
    ``"wish 'gate'"`` for an ``intent.wish`` with a ``name``, ``"custom wish (judged as preference)"`` without one."""
    wish = config["intent"].get("wish")
    if wish is None:
        return f"{config['intent']['mode']} mode"
    if isinstance(wish, dict) and wish.get("name"):
        return f"wish {wish_name(config)!r}"
    return f"custom wish (judged as {config['intent']['mode']})"


def metric_directions(config: dict) -> dict[str, bool]:
    """Every metric an evaluation of ``config`` records → whether higher is better."""
    directions = {metric.name: metric.higher_is_better for metric in registration(config).metrics}
    if measures_wish_score(config):
        directions[WISH_SCORE] = True
    return directions


def episode_metrics(config: dict, episodes: list[TensorDictBase]) -> list[dict[str, float]]:
    """Every metric of each complete episode: the registration's, and :data:`WISH_SCORE` when it is measured."""
    reg = registration(config)
    rows = [reg.episode_metrics(episode) for episode in episodes]
    if measures_wish_score(config):
        wish = make_wish(config)
        for row, episode in zip(rows, episodes):
            row[WISH_SCORE] = float(wish.episode_scores(episode.unsqueeze(0))[0])
    return rows


def fusion_line(fusion: dict, sources: dict | None = None) -> str:
    """``T_φ = 0.05 (calibrated), T_min = …``: the settings a table was evaluated with, and where each came from."""
    names = {"t_task": "T_φ", "t_min": "T_min", "t_max": "T_max", "eta": "η", "slope": "m"}
    if any(fusion.get(name) is None for name in names):
        return "not used (no method of this evaluation reads the fusion settings)"
    sources = sources or {}
    line = ", ".join(
        f"{symbol} = {fusion[name]:.4g}" + (f" ({sources[name]})" if name in sources else "")
        for name, symbol in names.items()
    )
    values = fusion.get("intent_values", "rudder")
    if values != "rudder" or "intent_values" in sources:  # the paper's values, unless chosen or asked for otherwise
        line += f"; intent values {values}" + (f" ({sources['intent_values']})" if "intent_values" in sources else "")
    if fusion.get("budget") is not None:
        floor = fusion.get("budget_floor") or 0.0
        source = f", {sources['budget_floor']}" if "budget_floor" in sources else ""
        line += f"; task-advantage budget: keeps {fusion['budget']:g} of the value above {floor:.4g}{source}"
    return line


def _spread(values: torch.Tensor, mask: torch.Tensor) -> float:
    high = values.masked_fill(~mask, -float("inf")).amax(-1)
    low = values.masked_fill(~mask, float("inf")).amin(-1)
    return float((high - low).mean())


def table_columns(config: dict) -> list[tuple[str, bool]]:
    """The table's columns: ``evaluate.columns`` if set, else the registration's main metrics."""
    reg = registration(config)
    directions = metric_directions(config)
    names = config["evaluate"]["columns"] or [
        *(metric.name for metric in reg.metrics if metric.main),
        *([WISH_SCORE] if WISH_SCORE in directions else []),
    ]
    unknown = [name for name in names if name not in directions]
    if unknown:
        raise ConfigError(
            f"evaluate.columns names unknown metrics {unknown} for {reg.name!r}; choose from {sorted(directions)}."
        )
    return [(name, directions[name]) for name in names]


def markdown_table(config: dict, results: dict) -> str:
    """The paper's layout: one row per method, ``mean ± std`` over seeds per metric."""
    columns = table_columns(config)
    header = ["Method"] + [f"{name.replace('_', ' ')} {'↑' if up else '↓'}" for name, up in columns]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for method, values in results.items():
        cells = [method]
        for name, _ in columns:
            shown = shown_in_mode(config, name)
            cells.append(f"{values[name]['mean']:.3f} ± {values[name]['std']:.3f}" if shown else "--")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _plots(config: dict, results: dict, traces: dict, out_dir) -> None:
    metrics = table_columns(config)
    figure = Figure(figsize=(4 * len(metrics), 3.2))
    axes = figure.subplots(1, len(metrics), squeeze=False)
    axes = axes[0]
    for axis, (name, _) in zip(axes, metrics):
        methods = list(results)
        axis.bar(methods, [results[m][name]["mean"] for m in methods], yerr=[results[m][name]["std"] for m in methods])
        axis.set_title(name.replace("_", " "))
        axis.tick_params(axis="x", rotation=45)
    figure.tight_layout()
    figure.savefig(out_dir / "metrics.png", dpi=100)
    if traces:
        figure = Figure(figsize=(6, 5))
        top, bottom = figure.subplots(2, 1, sharex=True)
        for method, trace in traces.items():
            top.plot(trace["temperature"], label=method)
            bottom.plot(trace["g"], label=method)
        top.set_ylabel("T_ψ")
        bottom.set_ylabel("g")
        bottom.set_xlabel("step")
        top.legend()
        figure.tight_layout()
        figure.savefig(out_dir / "temperature_trace.png", dpi=100)


def _calibration_summary(payload: dict | None) -> dict | None:
    if payload is None:
        return None
    summary = {**{k: payload[k] for k in ("settings", "measured", "rules")}, "rules_chosen_on": RULES_CHOSEN_ON}
    if "selection" in payload:  # fusion.calibration.select=predicted: the chosen candidate and what it predicted
        selection = payload["selection"]
        summary["selection"] = {
            **{k: selection[k] for k in ("select", "retention_budget", "within_budget")},
            "chosen": selection["front"][selection["chosen"]],
        }
        if selection.get("guarded_by_budget"):  # only then: results evaluated without a budget keep their summary
            summary["selection"]["guarded_by_budget"] = True
    if "intent_values" in payload:  # fusion.intent_values: auto, the values the front chose
        summary["intent_values"] = payload["intent_values"]
    return summary
