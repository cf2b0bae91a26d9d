"""The error a config that cannot run raises, and the range checks every section's ``__post_init__`` uses."""

from __future__ import annotations

import math

__all__ = ["ConfigError", "MAX_SEED"]


class ConfigError(ValueError):
    """A config that cannot run: an unknown key, a value of the wrong type or out of range. One line, no traceback."""

    __module__ = "torchrl_fusion.pipeline.config"  # where users import it from (tracebacks name it so)


def _positive(section: str, **values) -> None:
    for name, value in values.items():
        if value is None or not value > 0:
            raise ConfigError(f"{section}.{name} must be > 0, got {value}.")


def _non_negative(section: str, **values) -> None:
    for name, value in values.items():
        if value is None or value < 0:
            raise ConfigError(f"{section}.{name} must be >= 0, got {value}.")


# Seeds feed torch, numpy (< 2**32) and per-iteration offsets (seed + iteration, seed + 1000): room is kept for those.
MAX_SEED = 2**31 - 1


def _seed(section: str, **values) -> None:
    for name, value in values.items():
        if not 0 <= value <= MAX_SEED:
            raise ConfigError(f"{section}.{name} must lie in [0, {MAX_SEED}], got {value}.")


def _finite(section: str, **values) -> None:
    for name, value in values.items():
        if value is not None and not math.isfinite(value):
            raise ConfigError(f"{section}.{name} must be finite, got {value}.")
