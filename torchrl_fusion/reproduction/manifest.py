"""What a table folder asks for: ``results/<table>/reproduce.yaml``'s runs, sweeps expanded, each run's config."""

from __future__ import annotations

import copy
import os
from contextlib import contextmanager
from contextvars import ContextVar
from pathlib import Path

import yaml

from torchrl_fusion.pipeline.config import load_config

__all__ = ["RESULTS_DIR", "configs_loaded_once", "expand_sweeps", "run_config"]


RESULTS_DIR = Path(__file__).resolve().parents[2] / "results"


def expand_sweeps(table: dict) -> list[dict]:
    """The table's runs, each ``sweep`` entry expanded into one run per point, as a hydra multirun would.

    A sweep is ``{base: <config of the folder or ../other/run.yaml>, name: <format>, label: <format>, sweep: [<hydra sweep
    overrides, e.g. "fusion.t_max=0.25,0.5,1.0">], overrides: [<overrides of every point>], train: [...]}``; ``name`` and
    ``label`` are formatted with the point's values (``"tmax{fusion.t_max}"``). Each point is a run with that base and its
    overrides (see :func:`run_config`). Parsed and expanded by hydra's own override parser and ``BasicSweeper``.
    """
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
    from hydra.core.override_parser.overrides_parser import OverridesParser

    runs = []
    for spec in table["runs"]:
        if "sweep" not in spec:
            runs.append(spec)
            continue
        parsed = OverridesParser.create().parse_overrides(list(spec["sweep"]))
        for point in BasicSweeper.split_arguments(parsed, max_batch_size=None)[0]:
            values = dict(item.split("=", 1) for item in point)
            fields = {key.replace(".", "_"): value for key, value in values.items()}
            fmt = lambda text: text.format(**fields)  # noqa: E731
            runs.append(
                {
                    **{k: v for k, v in spec.items() if k not in ("sweep", "name", "label")},
                    "name": fmt(spec["name"]),
                    "label": fmt(spec.get("label", spec["name"])),
                    "overrides": [*point, *spec.get("overrides", [])],
                }
            )
    return runs


_LOADED: ContextVar[dict | None] = ContextVar("loaded_run_configs", default=None)


@contextmanager
def configs_loaded_once():
    """Within it, :func:`run_config` composes each file with each set of overrides once and hands out copies: a
    reproduction reads every run's config several times (its units, the borrowed baselines, ``SUMMARY.md``,
    ``CALIBRATION.md``), at about half a second a composition."""
    token = _LOADED.set({})
    try:
        yield
    finally:
        _LOADED.reset(token)


def _load(path: Path, overrides) -> dict:
    loaded = _LOADED.get()
    if loaded is None:
        return load_config(path, overrides)
    key = (str(Path(path).resolve()), tuple(overrides))
    if key not in loaded:
        loaded[key] = load_config(path, overrides)
    return copy.deepcopy(loaded[key])


def run_config(results_dir: Path, folder: str, spec: dict, overrides=()) -> tuple[dict, str]:
    """A run's config and how to cite it: ``<folder>/<name>.yaml``, or ``base`` + ``overrides`` with
    ``run.dir = <results>/<folder>/<name>`` and ``run.inherit`` = the base's run dir and what the base inherits."""
    if "base" not in spec:
        path = results_dir / folder / f"{spec['name']}.yaml"
        return _load(path, overrides), f"`{results_dir.name}/{folder}/{spec['name']}.yaml`"
    base_path = (results_dir / folder / spec["base"]).resolve()
    base = _load(base_path, ())
    inherit = [base["run"]["dir"], *base["run"]["inherit"]]
    # Run dirs are <results>/<table>/<run>, relative to the working directory: the base's, with this folder and name.
    run_dir = (Path(base["run"]["dir"]).parent.parent / folder / spec["name"]).as_posix()
    own = [*spec.get("overrides", []), f"run.dir={run_dir}", f"run.inherit=[{','.join(inherit)}]"]
    base_cite = os.path.normpath(f"{results_dir.name}/{folder}/{spec['base']}")
    cite = f"`{base_cite}` with `{' '.join(spec.get('overrides', []))}`"
    return _load(base_path, [*own, *overrides]), cite


def _selected_runs(results_dir: Path, only) -> list[tuple[str, dict]]:
    manifest = yaml.safe_load((results_dir / "manifest.yaml").read_text())
    wanted = {item.partition("/")[0]: item.partition("/")[2] for item in only} if only else None
    pending = [folder for folder in manifest.get("pending") or [] if wanted and folder in wanted]  # only by name
    runs = []
    for folder in manifest["tables"] + pending:
        if wanted is not None and folder not in wanted:
            continue
        for spec in expand_sweeps(yaml.safe_load((results_dir / folder / "reproduce.yaml").read_text())):
            if wanted is None or not wanted[folder] or wanted[folder] == spec["name"]:
                runs.append((folder, spec))
    return runs
