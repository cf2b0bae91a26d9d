"""Recipe configuration: one YAML file per environment, overridable with ``section.key=value`` arguments.

This is a small, dependency-free stand-in for hydra (not installed here): ``recipes/configs/<env>.yaml``
holds every stage's settings; command-line arguments such as ``task.total_frames=20000`` or
``fusion.t_max=0.5`` override single values (parsed as YAML scalars, so numbers, booleans, lists work).
"""
from __future__ import annotations

import copy
from pathlib import Path
from typing import Sequence

import yaml

__all__ = ["CONFIG_DIR", "ENVIRONMENTS", "load_config", "apply_overrides", "save_config"]

CONFIG_DIR = Path(__file__).resolve().parents[2] / "recipes" / "configs"
ENVIRONMENTS = ("grid", "pong", "highway")


def apply_overrides(config: dict, overrides: Sequence[str]) -> dict:
    """Returns a copy of ``config`` with ``section.key=value`` overrides applied.

    Unknown keys are an error (a typo should not silently do nothing); add a new key with ``+key=value``.
    """
    config = copy.deepcopy(config)
    for override in overrides:
        if "=" not in override:
            raise ValueError(f"override {override!r} must look like section.key=value.")
        key, raw = override.split("=", 1)
        allow_new = key.startswith("+")
        path = key.lstrip("+").split(".")
        node = config
        for part in path[:-1]:
            if not isinstance(node.get(part), dict):
                raise ValueError(f"override {override!r}: {part!r} is not a config section (sections: {sorted(node)}).")
            node = node[part]
        if path[-1] not in node and not allow_new:
            raise ValueError(f"override {override!r}: unknown key {path[-1]!r}; known keys here: {sorted(node)}.")
        node[path[-1]] = yaml.safe_load(raw)
    return config


def load_config(name: str | Path, overrides: Sequence[str] = ()) -> dict:
    """Loads ``recipes/configs/<name>.yaml`` (or a path) and applies the overrides.

    A config may start from another with ``defaults: <name>`` (a config of ``recipes/configs``, or a YAML path relative
    to the file); its own values are merged over the parent's.
    """
    path = Path(name)
    if not path.suffix:
        path = CONFIG_DIR / f"{name}.yaml"
    if not path.exists():
        available = sorted(p.stem for p in CONFIG_DIR.glob("*.yaml"))
        raise FileNotFoundError(f"no config {path}; available: {available}.")
    config = yaml.safe_load(path.read_text()) or {}
    parent = config.pop("defaults", None)
    if parent is not None:
        if Path(parent).suffix and not Path(parent).is_absolute():
            parent = path.parent / parent  # a YAML path is relative to the file naming it
        config = _merge(load_config(parent), config)
    if config.get("env", {}).get("name") not in ENVIRONMENTS:
        raise ValueError(f"{path}: env.name must be one of {ENVIRONMENTS}, got {config.get('env', {}).get('name')!r}.")
    return apply_overrides(config, overrides)


def _merge(base: dict, update: dict) -> dict:
    merged = copy.deepcopy(base)
    for key, value in update.items():
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = _merge(merged[key], value)
        else:
            merged[key] = copy.deepcopy(value)
    return merged


def save_config(config: dict, path: str | Path) -> None:
    Path(path).write_text(yaml.safe_dump(config, sort_keys=False))

