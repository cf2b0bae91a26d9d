"""The recipes' entry: a hydra-composed config, validated, then one stage (or the whole pipeline) run on it.

Each recipe in ``recipes/`` is a ``@hydra.main`` script over the package's configs (``pkg://torchrl_fusion.configs``)::

    python recipes/train_task.py env=highway fusion.t_max=2
    python recipes/evaluate.py --config-name quickstart run.dir=runs/mine
    python recipes/evaluate.py --config-name quickstart -m fusion.t_max=0.25,0.5 'run.dir=runs/sweep_${fusion.t_max}' \\
        'run.inherit=[runs/quickstart]'

A config that cannot run (an unknown key, a value of the wrong type or out of range, a target that cannot be
built) prints one line naming the setting and exits with status 2, without a traceback; so does a stage whose run
directory another process is writing (:class:`~torchrl_fusion.pipeline.run.RunDirectoryInUse`).
"""

from __future__ import annotations

import json
import sys
import time

from torchrl_fusion.pipeline.config import CONFIG_SEARCH_PATH, ConfigError, validate
from torchrl_fusion.pipeline.run import CheckpointDamaged, RunDirectoryInUse

__all__ = ["CONFIG_PATH", "STAGES", "preflight", "run_stage"]

CONFIG_PATH = CONFIG_SEARCH_PATH
STAGES = ("train_task", "train_vae", "train_intent", "train_morl", "evaluate", "quickstart", "label")


def _stage(stage: str, config: dict) -> dict:
    if stage == "label":
        from torchrl_fusion.labelling import serve_labelling

        serve_labelling(config)
        return {}
    if stage == "quickstart":
        from torchrl_fusion.pipeline.quickstart import run_pipeline

        start = time.perf_counter()
        summary = run_pipeline(config)
        print(
            f"\nResults ({summary['env']}, {config['intent']['mode']} mode) — {config['run']['dir']}/evaluation/results.md:\n"
        )
        print(summary["table"])
        print(f"\nfusion: {summary['fusion']}")
        print(
            f"action-value spreads over legal actions: {json.dumps({k: round(v, 3) for k, v in summary['spreads'].items()})}"
        )
        _print_verdict(summary["pattern"])
        print(f"total {time.perf_counter() - start:.0f} s")
        return summary
    from torchrl_fusion.pipeline import evaluation, intent, morl, task

    function = {
        "train_task": task.train_task,
        "train_vae": intent.train_vae,
        "train_intent": intent.train_intent,
        "train_morl": morl.train_morl,
        "evaluate": evaluation.evaluate,
    }[stage]
    start = time.perf_counter()
    result = function(config)
    if stage == "evaluate":
        from torchrl_fusion.pipeline.evaluation import fusion_line
        from torchrl_fusion.pipeline.verdicts import verdict_block

        print(result["table"])
        print(f"\nfusion: {fusion_line(result['fusion'], result['fusion_sources'])}")
        _print_verdict(verdict_block(config, result))
    else:
        print(json.dumps(result, indent=2, default=float))
    print(f"{stage}: {time.perf_counter() - start:.0f} s", file=sys.stderr)
    return result


def _print_verdict(lines: list[str]) -> None:
    if lines:
        print("\nVerdict on this run (95 % t-intervals over seeds):")
        print("\n".join(f"- {line}" for line in lines))


def preflight(config: dict) -> None:
    """Builds what every stage will build from ``config`` — the env registration (its specs probed), the user's wish,
    the intent featuriser, the reward shaping, the fusion operator and the table's columns — before anything is written
    to ``run.dir``, so that a config that cannot run fails at once with a :class:`ConfigError` naming the setting."""
    from torchrl_fusion.pipeline.evaluation import _fusion_operator, table_columns
    from torchrl_fusion.pipeline.factories import make_reward_shaping, make_simulated_human, registration

    _check_paths_and_logger(config)
    reg = registration(config)
    if not config["intent"]["score_file"]:
        make_simulated_human(config)
    features = config["intent"]["features"]
    if isinstance(features, str) and features != "vae":
        try:
            reg.features(features)
        except ValueError as err:
            raise ConfigError(str(err)) from None
    make_reward_shaping(config)
    _fusion_operator(config)
    table_columns(config)


_LOGGER_MODULES = {"tensorboard": "tensorboard", "wandb": "wandb", "mlflow": "mlflow"}
"""The package each optional torchrl logger needs."""


def _check_paths_and_logger(config: dict) -> None:
    """The files and packages a config names exist, before a stage writes anything: inherited runs, the user's score
    file, and the logger's package."""
    import importlib.util
    from pathlib import Path

    for path in config["run"]["inherit"] or []:
        if not Path(path).is_dir():
            raise ConfigError(f"run.inherit names {path}, which is not a directory (train that run first).")
    score_file = config["intent"]["score_file"]
    if score_file and not Path(score_file).is_file():
        raise ConfigError(f"intent.score_file names {score_file}, which does not exist (write it, or label episodes).")
    module = _LOGGER_MODULES.get(config["run"]["logger"])
    if module is not None and importlib.util.find_spec(module) is None:
        raise ConfigError(
            f"run.logger={config['run']['logger']} needs the {module!r} package, which is not installed "
            f"(pip install {module}, or run.logger=csv)."
        )


def _stage_inputs(stage: str, config: dict) -> None:
    """What ``stage`` reads from earlier stages is there (in ``run.dir`` or a ``run.inherit`` run), before it writes."""
    from pathlib import Path

    if stage not in ("train_intent", "train_morl", "label"):
        return
    roots = [Path(config["run"]["dir"]), *map(Path, config["run"]["inherit"] or [])]
    if not any((root / "trajectories" / "trajectories.json").exists() for root in roots):
        raise ConfigError(
            f"{stage} reads the episodes train_task stored, and neither run.dir ({roots[0]}) nor run.inherit holds a "
            f"trajectory storage: run train_task first, or inherit a run that did."
        )


_USER_FILE_ERRORS = (
    FileNotFoundError,
    FileExistsError,
    PermissionError,
    IsADirectoryError,
    BrokenPipeError,
    CheckpointDamaged,
)
"""Errors about a file the user must provide, fix or free: one line, exit 2."""


def _raised_by_an_interrupt(err: BaseException) -> bool:
    """Whether ``err`` was raised while a ``KeyboardInterrupt`` was being handled (somewhere in its chain)."""
    seen = set()
    while err is not None and id(err) not in seen:
        if isinstance(err, KeyboardInterrupt):
            return True
        seen.add(id(err))
        err = err.__cause__ or err.__context__
    return False


def _stop_interrupted(stage: str, cfg) -> None:
    """Ctrl-C: every stage keeps what it finished (checkpoints, stored episodes, journal entries), so the same
    command resumes; say so in one line and exit with 130, as a shell does."""
    if _debug():
        raise
    where = cfg.get("run", {}).get("dir", "run.dir") if hasattr(cfg, "get") else "run.dir"
    print(
        f"\ninterrupted: {stage} stopped; what it finished is kept in {where}. Run the same command again to resume.",
        file=sys.stderr,
    )
    sys.exit(130)


def _debug() -> bool:
    """Whether a user's error should show its traceback too (``HYDRA_FULL_ERROR=1`` or ``TORCHRL_FUSION_DEBUG=1``)."""
    import os

    return os.environ.get("HYDRA_FULL_ERROR") == "1" or os.environ.get("TORCHRL_FUSION_DEBUG") == "1"


def run_stage(stage: str, cfg) -> dict:
    """Validates ``cfg`` (as hydra composed it) and runs ``stage`` on it; a :class:`ConfigError` exits with status 2."""
    if stage not in STAGES:
        raise ValueError(f"unknown stage {stage!r}; choose from {STAGES}.")
    try:
        config = validate(cfg)
        if config["run"]["threads"] is not None:
            import torch

            torch.set_num_threads(config["run"]["threads"])
        preflight(config)
        _stage_inputs(stage, config)
        return _stage(stage, config)
    except (ConfigError, RunDirectoryInUse) as err:  # refused before anything is written
        print(f"error: {err}", file=sys.stderr)
        sys.exit(2)
    except KeyboardInterrupt:
        _stop_interrupted(stage, cfg)
    except Exception as err:
        if _raised_by_an_interrupt(err) and not _debug():
            _stop_interrupted(stage, cfg)  # Ctrl-C landed in a library's cleanup, which raised something else
        # A file the user must provide, fix or free (its message names it), also when a work unit met it; a bug
        # still shows its traceback.
        cause = err.__cause__ if type(err).__name__ == "UnitFailed" and err.__cause__ is not None else err
        if _debug() or not isinstance(cause, _USER_FILE_ERRORS):
            raise
        where = f"{str(err).split(' failed:')[0]}: " if cause is not err else ""
        print(f"error: {where}{cause} (TORCHRL_FUSION_DEBUG=1 shows the traceback)", file=sys.stderr)
        sys.exit(2)
