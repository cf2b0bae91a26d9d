"""The schemas of the recipes that drive many runs: ``recipes/reproduce.py`` (:class:`ReproduceConfig`, registered in
hydra's ``ConfigStore`` as ``reproduce_schema``) and ``recipes/tune_fusion.py`` (:class:`TuneConfig`,
``tune_schema``).

Each is the pipeline's own schema (:class:`~torchrl_fusion.pipeline.config.PipelineConfig`) with the driver's settings
in one more section, ``reproduce`` or ``tune``: so the command line is a stage recipe's — ``section.key=value``, checked
against the same schema, an unknown key naming the nearest ones — and every override outside the driver's section and
``backend`` is applied to each run the driver loads (:func:`run_overrides`). ``backend`` says where the driver's units
run.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, List, Optional

from hydra.core.config_store import ConfigStore

from torchrl_fusion.pipeline.config.checks import MAX_SEED, ConfigError
from torchrl_fusion.pipeline.config.schema import PipelineConfig

__all__ = ["DRIVER_SECTIONS", "ReproduceConfig", "ReproduceSettings", "TuneConfig", "TuneSettings", "run_overrides"]


@dataclass
class ReproduceSettings:
    """What ``recipes/reproduce.py`` does with ``results/manifest.yaml``'s tables."""

    only: Optional[List[str]] = None  # table folders of results/ (or FOLDER/RUN) to process; null: every table
    train: bool = False  # train the stages a run has no checkpoint for
    evaluate: bool = True  # false: with train, train only; alone, rewrite the tables from the last evaluations
    regenerate_trajectories: bool = False  # collect the task runs' storages again (checked bit for bit), nothing else

    def check(self) -> None:
        """Raises a :class:`ConfigError` naming the setting that cannot run."""
        if self.only is not None and (not self.only or not all(str(name).strip() for name in self.only)):
            raise ConfigError(f"reproduce.only names no table ({self.only!r}); null processes every table.")


@dataclass
class ReproduceConfig(PipelineConfig):
    reproduce: ReproduceSettings = field(default_factory=ReproduceSettings)


@dataclass
class TuneSettings:
    """What ``recipes/tune_fusion.py`` evaluates: a run's dynamic fusion over a grid of settings, on tuning seeds."""

    config: Optional[str] = None  # a run's YAML (e.g. results/pong_table5/preference.yaml); its checkpoints are read
    seed: Optional[int] = None  # the first tuning seed (never one of the run's reported evaluate seeds)
    seeds: int = 2  # tuning seeds
    episodes: int = 100  # episodes per seed
    # {section.key: [values]}: every point of the product (untyped: a typed dict node refuses dotted keys).
    grid: Any = None
    baselines: List[str] = field(default_factory=list)  # methods evaluated once on the same seeds (dqn, rudder, ...)
    out: Optional[str] = None  # write every row as JSON there

    def check(self) -> None:
        """Raises a :class:`ConfigError` naming the setting that cannot run (called by the recipe: a default has no
        run to tune, so it cannot be checked when the schema is built)."""
        if not self.config:
            raise ConfigError("tune.config names no run (tune.config=results/<table>/<run>.yaml).")
        if self.seed is None or not 0 <= self.seed <= MAX_SEED:
            raise ConfigError(f"tune.seed must be a tuning seed in [0, {MAX_SEED}], got {self.seed!r}.")
        if self.seeds < 1 or self.episodes < 1:
            raise ConfigError(f"tune.seeds and tune.episodes must be >= 1, got {self.seeds} and {self.episodes}.")
        if self.grid is not None and not isinstance(self.grid, dict):
            raise ConfigError(f"tune.grid is {{section.key: [values], ...}}, got {self.grid!r}.")
        for key, values in (self.grid or {}).items():
            if "." not in str(key) or not isinstance(values, list) or not values:
                raise ConfigError(f"tune.grid entries are section.key: [values], got {key}: {values!r}.")


@dataclass
class TuneConfig(PipelineConfig):
    tune: TuneSettings = field(default_factory=TuneSettings)


DRIVER_SECTIONS = ("reproduce", "tune", "backend")
"""The sections a driver reads itself; every other override goes to the runs it loads."""


def run_overrides(overrides) -> list[str]:
    """The command line's overrides that apply to every run a driver loads: all but the driver's own sections
    (:data:`DRIVER_SECTIONS`) and hydra's.

    Examples:
        >>> run_overrides(["reproduce.only=[grid]", "evaluate.seeds=2", "backend.name=ray", "+run.threads=1"])
        ['evaluate.seeds=2', '+run.threads=1']
    """
    kept = []
    for override in overrides:
        key = override.lstrip("+~").split("=", 1)[0]
        if key.split(".", 1)[0] not in (*DRIVER_SECTIONS, "hydra"):
            kept.append(override)
    return kept


ConfigStore.instance().store(name="reproduce_schema", node=ReproduceConfig)
ConfigStore.instance().store(name="tune_schema", node=TuneConfig)
