"""File writes that a kill cannot tear."""

from __future__ import annotations

import json
import os
import threading
from pathlib import Path

__all__ = ["atomic_write_json"]


def atomic_write_json(path: Path, payload) -> None:
    """Writes ``payload`` to a temporary of its own beside ``path`` (per process and thread), syncs it, then renames it
    over ``path``: a reader (or the next run after a kill) sees the old file or the new one, never a torn one."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{threading.get_ident()}.tmp")
    with open(tmp, "w") as f:
        json.dump(payload, f)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
