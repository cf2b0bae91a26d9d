"""The recipes' configuration: hydra structured configs, one typed schema per stage, every default here.

The schema (:class:`PipelineConfig`) is registered in hydra's ``ConfigStore`` as ``pipeline_schema``; the YAML
files shipped in :mod:`torchrl_fusion.configs` start from it (``defaults: [pipeline_schema, env: grid, _self_]``),
so a key that the schema does not have — in a YAML file or on the command line — is an error naming the key
and the file, a value of the wrong type is an error naming the setting, and :meth:`__post_init__` checks ranges.

The stages take the validated config as a plain ``dict`` (``OmegaConf.to_container``): picklable for collector
workers, storable in checkpoints, comparable across runs. Plug-ins are ``_target_`` nodes instantiated with
:func:`hydra.utils.instantiate`: the environment's registration (``env.registration``), the task network
(``task.network``), the intent featuriser (``intent.features``), the loss module (``intent.loss``), the reward
shaping (``task.shaping``), the user's wish (``intent.wish``) and the fusion operator (``fusion.operator``).

Examples:
    >>> config = load_config("quickstart", ["fusion.t_max=2", "run.dir=runs/example"])
    >>> config["fusion"]["t_max"], config["env"]["registration"]["_target_"]
    (2.0, 'torchrl_fusion.envs.registrations.grid')
"""

from torchrl_fusion.pipeline.config.checks import MAX_SEED, ConfigError
from torchrl_fusion.pipeline.config.drivers import ReproduceConfig, TuneConfig, run_overrides
from torchrl_fusion.pipeline.config.fusion import (
    FUSION_SETTINGS,
    INTENT_VALUES,
    PAPER_FUSION,
    RETENTION_ESTIMATORS,
    SELECTIONS,
    CalibrationRules,
    FusionConfig,
)
from torchrl_fusion.pipeline.config.loading import (
    CONFIG_DIR,
    CONFIG_SEARCH_PATH,
    apply_overrides,
    composition_error,
    load_config,
    save_config,
    validate,
)
from torchrl_fusion.pipeline.config.schema import (
    ALL_INTERFACES,
    BACKENDS,
    BackendConfig,
    EvaluateConfig,
    LabelConfig,
    PipelineConfig,
)
from torchrl_fusion.pipeline.config.stages import (
    DEFAULT_PAIRS,
    EPISODE_FORMATS,
    LOGGERS,
    METHODS,
    EnvConfig,
    EpisodeSource,
    IntentConfig,
    MorlConfig,
    RunConfig,
    TaskConfig,
    VAEConfig,
    episodes_to_label,
    user_labels_file,
)

__all__ = [
    "ALL_INTERFACES",
    "BACKENDS",
    "BackendConfig",
    "CONFIG_DIR",
    "CONFIG_SEARCH_PATH",
    "CalibrationRules",
    "ConfigError",
    "DEFAULT_PAIRS",
    "EPISODE_FORMATS",
    "EnvConfig",
    "EpisodeSource",
    "EvaluateConfig",
    "FUSION_SETTINGS",
    "FusionConfig",
    "INTENT_VALUES",
    "IntentConfig",
    "LOGGERS",
    "LabelConfig",
    "MAX_SEED",
    "METHODS",
    "MorlConfig",
    "PAPER_FUSION",
    "PipelineConfig",
    "RETENTION_ESTIMATORS",
    "ReproduceConfig",
    "RunConfig",
    "SELECTIONS",
    "TaskConfig",
    "TuneConfig",
    "VAEConfig",
    "apply_overrides",
    "composition_error",
    "episodes_to_label",
    "user_labels_file",
    "load_config",
    "run_overrides",
    "save_config",
    "validate",
]
