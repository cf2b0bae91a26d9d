"""Units of work that fail on purpose, for testing the backends' retries (importable by a Ray worker)."""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["die_once", "raise_value_error"]


def die_once(marker: str, value):
    """Kills its own process the first time it runs (``marker`` does not exist yet), as a node or an out-of-memory
    kill would; returns ``value`` on the next try. Each try appends a line to ``marker``."""
    path = Path(marker)
    first = not path.exists()
    with open(path, "a") as f:
        f.write(f"{os.getpid()}\n")
    if first:
        os._exit(1)
    return value


def raise_value_error(message: str):
    """Raises ``ValueError(message)``: a unit whose own code fails (not retried)."""
    raise ValueError(message)
