"""The recipes' entry: a hydra-composed config, validated, then one stage (or the whole pipeline) run on it.

Each recipe in ``recipes/`` is a ``hydra.main`` script over the package's configs (``pkg://torchrl_fusion.configs``),
made by :func:`stage_main`::

    python recipes/train_task.py env=highway fusion.t_max=2
    python recipes/evaluate.py --config-name quickstart run.dir=runs/mine
    python recipes/evaluate.py --config-name quickstart -m fusion.t_max=0.25,0.5 'run.dir=runs/sweep_${fusion.t_max}' \\
        'run.inherit=[runs/quickstart]'

A config that cannot run (an unknown key, a value of the wrong type or out of range, a target that cannot be
built) prints one line naming the setting and exits with status 2, without a traceback; so does a stage whose run
directory another process is writing (:class:`~torchrl_fusion.pipeline.run.RunDirectoryInUse`). What Hydra itself
would call from the config's ``hydra`` node (callbacks, logging factories) is checked before Hydra runs
(:func:`~torchrl_fusion.pipeline.targets.check_hydra_node`).
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass

from torchrl_fusion.data import ScoreFileError, StorageDamaged
from torchrl_fusion.pipeline.config import (
    CONFIG_SEARCH_PATH,
    ConfigError,
    PipelineConfig,
    ReproduceConfig,
    TuneConfig,
    user_labels_file,
    validate,
)
from torchrl_fusion.pipeline.run import CheckpointDamaged, RunDirectoryInUse

__all__ = [
    "CONFIG_PATH",
    "Stage",
    "driver_main",
    "preflight",
    "print_summary",
    "recipe_main",
    "run_stage",
    "stage_main",
]

CONFIG_PATH = CONFIG_SEARCH_PATH


def print_summary(config: dict, result: dict) -> None:
    """A stage's summary as JSON (what the training stages print)."""
    print(json.dumps(result, indent=2, default=float))


@dataclass(frozen=True)
class Stage:
    """One step of the pipeline as a recipe runs it: what it computes from a validated config, and what it prints.

    Args:
        name (str): the stage's name (``python -m torchrl_fusion <name>``; the messages name it).
        run (callable): ``config -> summary``, e.g. :func:`~torchrl_fusion.pipeline.task.train_task`.

    Keyword Args:
        report (callable, optional): ``(config, summary) -> None``, what the recipe prints. Defaults to
            :func:`print_summary`.
        reads_episodes (bool, optional): whether it reads the episodes ``train_task`` stored (checked before it
            writes anything). Defaults to ``False``.

    Examples:
        >>> from torchrl_fusion.pipeline.task import train_task
        >>> TRAIN_TASK = Stage("train_task", train_task)
        >>> main = stage_main(TRAIN_TASK)  # a recipe's command line; main() reads sys.argv
    """

    name: str
    run: Callable[[dict], dict]
    report: Callable[[dict, dict], None] = print_summary
    reads_episodes: bool = False


def _run_reported(stage: Stage, config: dict) -> dict:
    start = time.perf_counter()
    result = stage.run(config)
    stage.report(config, result)
    print(f"{stage.name}: {time.perf_counter() - start:.0f} s", file=sys.stderr)
    return result


def preflight(config: dict) -> None:
    """Builds what every stage will build from ``config`` — the env registration (its specs probed), the user's wish,
    the intent featuriser, the reward shaping, the fusion operator and the table's columns — before anything is written
    to ``run.dir``, so that a config that cannot run fails at once with a :class:`ConfigError` naming the setting."""
    from torch import nn

    from torchrl_fusion.envs.registration import IntentFeatures
    from torchrl_fusion.pipeline.actors import fusion_operator
    from torchrl_fusion.pipeline.factories import make_reward_shaping, registration
    from torchrl_fusion.pipeline.reporting import table_columns
    from torchrl_fusion.pipeline.targets import check_targets
    from torchrl_fusion.pipeline.wishes import make_simulated_human

    _check_paths_and_logger(config)
    reg = registration(config)
    try:  # one env of one sub-environment, never stepped: its arguments (grid sizes, ...) are checked by building it
        reg.probe()
    except (ValueError, TypeError) as err:
        raise ConfigError(f"env.registration: {err}") from None
    if not user_labels_file(config["intent"]):
        make_simulated_human(config)
    features = config["intent"]["features"]
    if isinstance(features, str) and features != "vae":
        try:
            reg.features(features)
        except ValueError as err:
            raise ConfigError(str(err)) from None
    # The slots a later stage builds are checked now too, without calling anything.
    for node, what, kinds in (
        (features, "intent.features", (IntentFeatures,)),
        (config["intent"]["loss"], "intent.loss", (nn.Module,)),
        (config["task"].get("network"), "task.network", (nn.Module,)),
    ):
        if isinstance(node, dict):
            check_targets(node, what, kinds)
    make_reward_shaping(config)
    fusion_operator(config["fusion"]["operator"])
    table_columns(config)


_LOGGER_MODULES = {"tensorboard": "tensorboard", "wandb": "wandb", "mlflow": "mlflow"}
"""The package each optional torchrl logger needs."""


def _check_paths_and_logger(config: dict) -> None:
    """The files and packages a config names exist, before a stage writes anything: inherited runs, the user's score
    or comparison file, and the logger's package."""
    import importlib.util
    from pathlib import Path

    for path in config["run"]["inherit"] or []:
        if Path(path).resolve() == Path(config["run"]["dir"]).resolve():
            raise ConfigError(f"run.inherit names run.dir itself ({path}): a run inherits from other runs.")
        if not Path(path).is_dir():
            raise ConfigError(f"run.inherit names {path}, which is not a directory (train that run first).")
    for key in ("score_file", "pair_file"):
        path = config["intent"].get(key)
        if path and not Path(path).is_file():
            raise ConfigError(f"intent.{key} names {path}, which does not exist (write it, or label episodes).")
    module = _LOGGER_MODULES.get(config["run"]["logger"])
    if module is not None and importlib.util.find_spec(module) is None:
        raise ConfigError(
            f"run.logger={config['run']['logger']} needs the {module!r} package, which is not installed "
            f"(pip install {module}, or run.logger=csv)."
        )


def _stage_inputs(stage: Stage, config: dict) -> None:
    """What ``stage`` reads from earlier stages is there (in ``run.dir`` or a ``run.inherit`` run), before it writes."""
    from pathlib import Path

    if not stage.reads_episodes:
        return
    roots = [Path(config["run"]["dir"]), *map(Path, config["run"]["inherit"] or [])]
    if not any((root / "trajectories" / "trajectories.json").exists() for root in roots):
        raise ConfigError(
            f"{stage.name} reads the episodes train_task stored, and neither run.dir ({roots[0]}) nor run.inherit holds a "
            f"trajectory storage: run train_task first, or inherit a run that did."
        )


_USER_FILE_ERRORS = (
    FileNotFoundError,
    FileExistsError,
    PermissionError,
    IsADirectoryError,
    NotADirectoryError,
    BrokenPipeError,
    CheckpointDamaged,
    StorageDamaged,
    ScoreFileError,
    ConfigError,  # met inside a work unit (a checkpoint trained with other settings)
)
"""Errors about a setting or a file the user must provide, fix or free: one line, exit 2."""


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


def run_stage(stage: Stage, cfg) -> dict:
    """Validates ``cfg`` (as hydra composed it) and runs ``stage`` on it, then prints its report; a
    :class:`ConfigError` exits with status 2, Ctrl-C with 130."""
    if not isinstance(stage, Stage):
        raise TypeError(f"run_stage runs a Stage, got {stage!r}.")
    try:
        config = validate(cfg)
        if config["run"]["threads"] is not None:
            import torch

            torch.set_num_threads(config["run"]["threads"])
        preflight(config)
        _stage_inputs(stage, config)
        return _run_reported(stage, config)
    except (ConfigError, RunDirectoryInUse) as err:  # refused before anything is written
        print(f"error: {err}", file=sys.stderr)
        sys.exit(2)
    except KeyboardInterrupt:
        _stop_interrupted(stage.name, cfg)
    except Exception as err:
        if _raised_by_an_interrupt(err) and not _debug():
            _stop_interrupted(stage.name, cfg)  # Ctrl-C landed in a library's cleanup, which raised something else
        _exit_if_users(err)
        raise


def _exit_if_users(err: BaseException) -> None:
    """A setting or a file the user must provide, fix or free (:data:`_USER_FILE_ERRORS`; its message names it),
    also when a work unit met it: one line and exit 2. Otherwise (a bug, which keeps its traceback) it returns."""
    cause = err.__cause__ if type(err).__name__ == "UnitFailed" and err.__cause__ is not None else err
    if _debug() or not isinstance(cause, _USER_FILE_ERRORS):
        return
    where = f"{str(err).split(' failed:')[0]}: " if cause is not err else ""
    print(f"error: {where}{cause} (TORCHRL_FUSION_DEBUG=1 shows the traceback)", file=sys.stderr)
    sys.exit(2)


def recipe_main(main) -> None:
    """Runs an argparse recipe's ``main`` (``recipes/fusion_front.py``, ``tune_fusion.py`` …) as :func:`run_stage`
    runs a stage: a config refused, a file missing or damaged — the user's to fix — and the recipe's own refusals
    (``raise SystemExit("...")``) end as one ``error: ...`` line with exit status 2; Ctrl-C as one line with 130; a
    bug keeps its traceback.

    Examples:
        >>> def main():
        ...     raise SystemExit("--seeds must be >= 1.")
        >>> recipe_main(main)  # doctest: +SKIP
        error: --seeds must be >= 1.
    """
    try:
        main()
    except SystemExit as err:
        if not isinstance(err.code, str):
            raise
        print(f"error: {err.code.removeprefix('error: ')}", file=sys.stderr)
        sys.exit(2)
    except KeyboardInterrupt:
        if _debug():
            raise
        print("\ninterrupted.", file=sys.stderr)
        sys.exit(130)
    except Exception as err:
        _exit_if_users(err)
        raise


def _hydra_command(task, config_name: str, schema: type | None = None):
    """``main()`` of a ``hydra.main`` recipe over the package's configs: the command line checked first
    (:func:`~torchrl_fusion.pipeline.hydra_checks.check_hydra_command`; a refusal is one line, exit 2), then ``task``
    called on the composed config."""
    import hydra

    from torchrl_fusion.pipeline.hydra_checks import check_hydra_command

    task.__module__ = "__main__"  # hydra names the job after the calling script
    hydra_main = hydra.main(config_path=CONFIG_PATH, config_name=config_name, version_base=None)(task)

    def main() -> None:
        try:
            check_hydra_command(sys.argv[1:], config_name, sys.argv[0], CONFIG_PATH, schema or PipelineConfig)
        except ConfigError as err:
            print(f"error: {err}", file=sys.stderr)
            sys.exit(2)
        hydra_main()

    return main


def stage_main(stage: Stage, config_name: str = "config"):
    """The command line of a stage recipe: ``hydra.main`` over the package's configs, calling :func:`run_stage`.

    Hydra instantiates ``hydra.callbacks`` and configures logging from ``hydra.job_logging`` before the task
    function runs, so the config is composed and those are checked first
    (:func:`~torchrl_fusion.pipeline.targets.check_hydra_node`): a YAML passed with ``--config-dir`` whose ``hydra``
    node names ``builtins.open`` is refused in one line (exit 2) instead of being called.

    Args:
        stage (Stage): what the recipe runs (:mod:`torchrl_fusion.pipeline.stages`).
        config_name (str, optional): the config used without ``--config-name``. Defaults to ``"config"``.

    Examples:
        >>> from torchrl_fusion.pipeline.stages import TRAIN_TASK
        >>> main = stage_main(TRAIN_TASK)  # in recipes/train_task.py; main() reads sys.argv
    """
    if not isinstance(stage, Stage):
        raise TypeError(f"stage_main runs a Stage, got {stage!r}.")

    def task(cfg) -> None:
        run_stage(stage, cfg)

    return _hydra_command(task, config_name)


def driver_main(run: Callable[[dict, list, dict], None], config_name: str, section: str):
    """The command line of a recipe that drives many runs (``recipes/reproduce.py``, ``recipes/tune_fusion.py``):
    ``hydra.main`` over the package's ``config_name`` — the pipeline's schema with the driver's ``section``
    (:mod:`~torchrl_fusion.pipeline.config.drivers`) —, calling ``run(settings, overrides, backend)``: the section's
    settings (checked), the command line's overrides for every run the driver loads
    (:func:`~torchrl_fusion.pipeline.config.run_overrides`) and the ``backend`` section. Refusals and Ctrl-C end as
    :func:`recipe_main` ends them.

    Examples:
        >>> def run(settings, overrides, backend): ...
        >>> main = driver_main(run, "reproduce", "reproduce")  # in recipes/reproduce.py; main() reads sys.argv
    """
    if section not in ("reproduce", "tune"):
        raise ValueError(f"driver_main drives the reproduce or tune section, got {section!r}.")

    def task(cfg) -> None:
        from hydra.core.hydra_config import HydraConfig
        from omegaconf import OmegaConf

        from torchrl_fusion.pipeline.config import run_overrides

        def body() -> None:
            try:
                getattr(_checked_object(cfg), section).check()
                settings = OmegaConf.to_container(cfg[section], resolve=True)
                run(settings, run_overrides(HydraConfig.get().overrides.task), OmegaConf.to_container(cfg.backend))
            except ConfigError as err:  # a setting of the driver's or of a run it loads: one line, exit 2
                raise SystemExit(str(err)) from None
            except KeyboardInterrupt:
                if _debug():
                    raise
                print(f"\ninterrupted: {_INTERRUPTED[section]}", file=sys.stderr)
                sys.exit(130)

        recipe_main(body)

    return _hydra_command(task, config_name, {"reproduce": ReproduceConfig, "tune": TuneConfig}[section])


_INTERRUPTED = {
    "reproduce": "reproduce stopped; the stages it trained and the evaluation units it finished are kept in the runs' "
    "directories. Run the same command again to resume.",
    "tune": "tune_fusion stopped; its rows are printed at the end, so none was written. Run the same command again.",
}
"""What a driver's Ctrl-C leaves, in one line (exit 130)."""


def _checked_object(cfg):
    """The composed config as its schema's dataclass (every section's ``__post_init__`` checks run)."""
    from omegaconf import OmegaConf
    from omegaconf.errors import OmegaConfBaseException

    try:
        return OmegaConf.to_object(cfg)
    except OmegaConfBaseException as err:
        from torchrl_fusion.pipeline.config.messages import one_line

        raise ConfigError(one_line(err)) from None
