"""Recipe `tune_fusion`: a run's dynamic fusion over a grid of settings, on tuning seeds that are never reported.

Usage: python recipes/tune_fusion.py CONFIG --seed 500 --seeds 2 --episodes 100
                                     --grid fusion.t_max=2,5,10 fusion.eta=0,10 [--set SECTION.KEY=VALUE ...]
                                     [--baselines dqn rudder] [--out FILE.json] [--backend local|ray [--threads T]]

CONFIG is a run's YAML (e.g. ``results/pong_table5/preference.yaml``); its checkpoints are read, nothing is written
into its run directory except caches: ``calibration.json`` when a grid point leaves a setting null (calibrated), and
``checkpoints/intent_continuation.pt`` with ``fusion.intent_values=task_continuation``. The tuning
seeds ``--seed … --seed + --seeds − 1`` must not overlap the config's own ``evaluate`` seeds (the reported ones):
a setting chosen on the seeds it is reported on would be a result tuned by interaction on the test sample. Prints
one markdown row per grid point (and per baseline): every metric's mean over the seeds with its 95 % interval.
"""

import argparse
import itertools
import json
import time
from pathlib import Path

from torchrl_fusion.backends import WorkUnit, make_backend
from torchrl_fusion.evaluation.statistics import interval as _interval
from torchrl_fusion.pipeline import load_config
from torchrl_fusion.pipeline.calibration import resolve_fusion
from torchrl_fusion.pipeline.cli import recipe_main
from torchrl_fusion.pipeline.evaluation import evaluation_unit


def _grid(items: list[str]) -> list[list[str]]:
    """``["a=1,2", "b=3"]`` → ``[["a=1", "b=3"], ["a=2", "b=3"]]``."""
    axes = []
    for item in items:
        key, sep, values = item.partition("=")
        if not sep or not values:
            raise SystemExit(f"--grid entries are SECTION.KEY=V1,V2,...; got {item!r}.")
        axes.append([f"{key}={value}" for value in values.split(",")])
    return [list(point) for point in itertools.product(*axes)] if axes else [[]]


def main() -> None:
    parser = argparse.ArgumentParser(prog="recipes/tune_fusion.py", description=__doc__.splitlines()[0])
    parser.add_argument("config", type=Path, help="a run's YAML config (its checkpoints are evaluated)")
    parser.add_argument("--seed", type=int, required=True, help="the first tuning seed")
    parser.add_argument("--seeds", type=int, default=2, help="tuning seeds (default 2)")
    parser.add_argument("--episodes", type=int, default=100, help="episodes per seed (default 100)")
    parser.add_argument("--grid", nargs="*", default=[], metavar="SECTION.KEY=V1,V2", help="the settings to try")
    parser.add_argument("--set", nargs="*", default=[], metavar="SECTION.KEY=VALUE", help="overrides for every point")
    parser.add_argument("--baselines", nargs="*", default=[], help="methods evaluated once on the same seeds")
    parser.add_argument("--out", type=Path, help="write every row as JSON here")
    parser.add_argument("--backend", choices=["local", "ray"], default="local")
    parser.add_argument("--threads", type=int, help="ray: torch threads per unit")
    args = parser.parse_args()
    if args.seeds < 1 or args.episodes < 1:
        raise SystemExit("--seeds and --episodes must be >= 1.")

    scale = [f"evaluate.seed={args.seed}", f"evaluate.seeds={args.seeds}", f"evaluate.episodes={args.episodes}"]
    reported = load_config(args.config, args.set)["evaluate"]
    overlap = set(range(args.seed, args.seed + args.seeds)) & set(
        range(reported["seed"], reported["seed"] + reported["seeds"])
    )
    if overlap:
        raise SystemExit(
            f"tuning seeds {args.seed}…{args.seed + args.seeds - 1} overlap the seeds {args.config} reports "
            f"({reported['seed']}…{reported['seed'] + reported['seeds'] - 1}): {sorted(overlap)}. Tune on other seeds."
        )
    rows = [(method, [], method) for method in args.baselines]
    rows += [(" ".join(point) or "(the config's settings)", point, "dynamic") for point in _grid(args.grid)]
    units, configs = [], {}
    for label, point, method in rows:
        config = load_config(args.config, [*args.set, *point, *scale, f"evaluate.methods=[{method}]"])
        config, sources = resolve_fusion(config)  # calibrated settings are computed here, once per point
        configs[label] = (config, sources["settings"])
        for index in range(args.seeds):
            units.append(WorkUnit(f"{label} seed {args.seed + index}", evaluation_unit, (config, method, index)))
    backend = make_backend({"name": args.backend, "threads": args.threads, "num_cpus": None})
    started = time.perf_counter()
    metrics: dict[str, list[dict]] = {}
    for unit, result in backend.run(units, desc="tune"):
        metrics.setdefault(unit.key.rsplit(" seed ", 1)[0], []).append(result["metrics"])
    names = list(next(iter(metrics.values()))[0])
    print(
        f"\n{args.config}: {args.seeds} seeds × {args.episodes} episodes (seeds {args.seed}…{args.seed + args.seeds - 1})"
    )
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
        out.append({"setting": label, "method": method, "fusion": fusion, "sources": sources, "metrics": stats})
    print(f"(* calibrated from stored data; {time.perf_counter() - started:.0f} s)")
    if args.out:
        args.out.write_text(json.dumps(out, indent=2))


if __name__ == "__main__":
    recipe_main(main)
