"""Composing a config with hydra (a YAML file or a package config plus overrides), validating it against the schema,
saving it."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import yaml
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from hydra.errors import HydraException
from omegaconf import OmegaConf
from omegaconf.errors import ConfigKeyError, OmegaConfBaseException

from torchrl_fusion.pipeline.config.checks import ConfigError
from torchrl_fusion.pipeline.config.messages import key_error_in, nearest_keys, one_line, unknown_key
from torchrl_fusion.pipeline.config.schema import PipelineConfig

__all__ = [
    "CONFIG_DIR",
    "CONFIG_SEARCH_PATH",
    "apply_overrides",
    "composition_error",
    "load_config",
    "save_config",
    "validate",
]


CONFIG_DIR = Path(__file__).resolve().parents[2] / "configs"


CONFIG_SEARCH_PATH = "pkg://torchrl_fusion.configs"


def validate(config) -> dict:
    """A composed config (``DictConfig`` or dict) checked against :class:`PipelineConfig`, as a plain dict.

    Raises:
        ConfigError: an unknown key, a value of the wrong type, or a value out of range — naming the setting.
    """
    try:
        schema = OmegaConf.structured(PipelineConfig)
        # As plain containers: a DictConfig that hydra composed carries flags that let `+section.new_key` through
        # the schema's merge; a plain dict does not.
        plain = OmegaConf.to_container(config, resolve=False) if OmegaConf.is_config(config) else config
        merged = OmegaConf.merge(schema, plain)
        OmegaConf.to_object(merged)  # runs every section's __post_init__ checks
        return OmegaConf.to_container(merged, resolve=True)
    except ConfigError:
        raise
    except ConfigKeyError as err:
        raise ConfigError(unknown_key(err, PipelineConfig)) from None
    except (OmegaConfBaseException, HydraException, ValueError) as err:
        raise ConfigError(one_line(err)) from None


def composition_error(err: BaseException, schema: type = PipelineConfig) -> ConfigError:
    """Hydra's error composing a config (an override that does not parse or merge, a config group option or file
    that does not exist) as one line, with the nearest keys of ``schema`` for an unknown one."""
    unknown = key_error_in(err)
    return ConfigError(one_line(err) + (nearest_keys(unknown, schema)[1] if unknown is not None else ""))


def load_config(name: str | Path = "config", overrides: Sequence[str] = ()) -> dict:
    """Composes a config with hydra (``name`` in :mod:`torchrl_fusion.configs`, or a YAML path) and validates it.

    A YAML path may start from the package's configs or from configs beside it through its ``defaults`` list
    (``- /quickstart@_here_``: the package's quickstart; the file's own folder's parent is on the search path too,
    so ``results/<table>/<run>.yaml`` can start from ``- /grid/task@_here_``).

    Args:
        name (str or path): ``"config"`` (grid), ``"quickstart"``, or a YAML file.
        overrides (sequence of str): hydra overrides, ``section.key=value`` (``+key=value`` is not allowed: the
            schema has every key), ``env=highway`` for a config group.

    Raises:
        ConfigError: naming the key, the file or the setting that is wrong.
    """
    path = Path(name)
    if path.suffix in (".yaml", ".yml"):
        if not path.exists():
            raise ConfigError(f"no config file {path}.")
        config_dir, config_name = path.resolve().parent, path.stem
        search = [f"file://{config_dir.parent}", CONFIG_SEARCH_PATH]
    else:
        config_dir, config_name = CONFIG_DIR, str(name)
        search = [CONFIG_SEARCH_PATH]
        if not (CONFIG_DIR / f"{config_name}.yaml").exists():
            available = sorted(p.stem for p in CONFIG_DIR.glob("*.yaml"))
            raise ConfigError(
                f"no config {config_name!r} in torchrl_fusion/configs; available: {available}, or a YAML path."
            )
    GlobalHydra.instance().clear()
    try:
        with initialize_config_dir(config_dir=str(config_dir), version_base=None):
            composed = compose(
                config_name=config_name, overrides=[*overrides, f"hydra.searchpath=[{','.join(search)}]"]
            )
    except (OmegaConfBaseException, HydraException, yaml.YAMLError) as err:  # YAML: e.g. a !!python tag, refused
        raise composition_error(err) from None
    finally:
        GlobalHydra.instance().clear()
    composed = (
        OmegaConf.masked_copy(composed, [k for k in composed if k != "hydra"]) if "hydra" in composed else composed
    )
    return validate(composed)


def apply_overrides(config: dict, overrides: Sequence[str]) -> dict:
    """A validated copy of ``config`` with ``section.key=value`` overrides (values parsed as YAML).

    For configs already composed (in tests and in the reproduction driver); the recipes take overrides through hydra.
    """
    merged = OmegaConf.create(config)
    for override in overrides:
        if "=" not in override:
            raise ConfigError(f"override {override!r} must look like section.key=value.")
        key, raw = override.split("=", 1)
        OmegaConf.update(merged, key, yaml.safe_load(raw), merge=False, force_add=True)
    return validate(merged)


def save_config(config: dict, path: str | Path) -> None:
    Path(path).write_text(yaml.safe_dump(config, sort_keys=False))
