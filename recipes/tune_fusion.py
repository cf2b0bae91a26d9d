"""Recipe `tune_fusion`: a run's dynamic fusion over a grid of settings, on tuning seeds that are never reported.

Usage: python recipes/tune_fusion.py tune.config=CONFIG tune.seed=500 [tune.seeds=2] [tune.episodes=100]
                                     ['tune.grid={fusion.t_max: [2, 5, 10], fusion.eta: [0, 10]}']
                                     [tune.baselines=[dqn,rudder]] [tune.out=FILE.json]
                                     [backend.name=ray [backend.threads=T]] [section.key=value ...]   (--help)

CONFIG is a run's YAML (e.g. ``results/pong_table5/preference.yaml``); its checkpoints are read, nothing is written
into its run directory except caches: ``calibration.json`` when a grid point leaves a setting null (calibrated), and
``checkpoints/intent_continuation.pt`` with ``fusion.intent_values=task_continuation``. The tuning
seeds ``tune.seed … tune.seed + tune.seeds − 1`` must not overlap the config's own ``evaluate`` seeds (the reported
ones): a setting chosen on the seeds it is reported on would be a result tuned by interaction on the test sample. Every
other override (``fusion.budget=null``) applies to every point, checked against the pipeline's schema as a stage
recipe's overrides are. Prints one markdown row per grid point (and per baseline): every metric's mean over the seeds
with its 95 % interval; ``tune.out`` holds the same with every seed's value, in seed order.
"""

import itertools
import json
import time
from pathlib import Path

from torchrl_fusion.backends import WorkUnit, make_backend
from torchrl_fusion.evaluation.statistics import interval as _interval
from torchrl_fusion.pipeline import load_config
from torchrl_fusion.pipeline.calibration import resolve_fusion
from torchrl_fusion.pipeline.cli import driver_main
from torchrl_fusion.pipeline.evaluation import evaluation_unit


def _value(value) -> str:
    """A grid value as a hydra override writes it."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(_value(v) for v in value) + "]"
    return str(value)


def _grid(grid: dict) -> list[list[str]]:
    """``{"a": [1, 2], "b": [3]}`` → ``[["a=1", "b=3"], ["a=2", "b=3"]]``."""
    axes = [[f"{key}={_value(value)}" for value in values] for key, values in grid.items()]
    return [list(point) for point in itertools.product(*axes)] if axes else [[]]


def run(tune: dict, overrides: list[str], backend: dict) -> None:
    config_path, first, seeds, episodes = Path(tune["config"]), tune["seed"], tune["seeds"], tune["episodes"]
    scale = [f"evaluate.seed={first}", f"evaluate.seeds={seeds}", f"evaluate.episodes={episodes}"]
    reported = load_config(config_path, overrides)["evaluate"]
    overlap = set(range(first, first + seeds)) & set(range(reported["seed"], reported["seed"] + reported["seeds"]))
    if overlap:
        raise SystemExit(
            f"tuning seeds {first}…{first + seeds - 1} overlap the seeds {config_path} reports "
            f"({reported['seed']}…{reported['seed'] + reported['seeds'] - 1}): {sorted(overlap)}. Tune on other seeds."
        )
    rows = [(method, [], method) for method in tune["baselines"]]
    rows += [(" ".join(point) or "(the config's settings)", point, "dynamic") for point in _grid(tune["grid"] or {})]
    units, configs = [], {}
    for label, point, method in rows:
        config = load_config(config_path, [*overrides, *point, *scale, f"evaluate.methods=[{method}]"])
        config, sources = resolve_fusion(config)  # calibrated settings are computed here, once per point
        configs[label] = (config, sources["settings"])
        for index in range(seeds):
            units.append(WorkUnit(f"{label} seed {first + index}", evaluation_unit, (config, method, index)))
    backend = make_backend(backend)
    started = time.perf_counter()
    by_seed: dict[str, dict[int, dict]] = {}
    for unit, result in backend.run(units, desc="tune"):
        label, seed = unit.key.rsplit(" seed ", 1)
        by_seed.setdefault(label, {})[int(seed)] = result["metrics"]
    metrics = {label: [seeds_[s] for s in sorted(seeds_)] for label, seeds_ in by_seed.items()}  # in seed order
    names = list(next(iter(metrics.values()))[0])
    print(f"\n{config_path}: {seeds} seeds × {episodes} episodes (seeds {first}…{first + seeds - 1})")
    print("| setting | T_φ, T_min, T_max, η, m | " + " | ".join(names) + " |")
    print("|---|---|" + "---|" * len(names))
    out = []
    for label, _, method in rows:
        config, sources = configs[label]
        fusion = config["fusion"]
        settings = ", ".join(
            f"{fusion[k]:.4g}" + ("*" if sources[k] == "calibrated" else "")
            for k in ("t_task", "t_min", "t_max", "eta", "slope")
        )
        stats = {name: _interval([m[name] for m in metrics[label]]) for name in names}
        cells = [f"{mean:.3f} [{low:.3f}, {high:.3f}]" for mean, low, high in stats.values()]
        print(f"| {label} | {settings if method == 'dynamic' else '—'} | " + " | ".join(cells) + " |")
        per_seed = {name: [m[name] for m in metrics[label]] for name in names}  # seeds tune.seed, tune.seed + 1, ...
        out.append(
            {
                "setting": label,
                "method": method,
                "fusion": fusion,
                "sources": sources,
                "metrics": stats,
                "per_seed": per_seed,
            }
        )
    print(f"(* calibrated from stored data; {time.perf_counter() - started:.0f} s)")
    if tune["out"]:
        Path(tune["out"]).write_text(json.dumps(out, indent=2))


main = driver_main(run, "tune_fusion", "tune")

if __name__ == "__main__":
    main()
