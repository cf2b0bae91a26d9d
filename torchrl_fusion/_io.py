"""File writes that a kill cannot tear, and the digests that pin a file's content."""

from __future__ import annotations

import hashlib
import json
import os
import threading
from pathlib import Path

__all__ = ["atomic_write_json", "sha256_of"]


def atomic_write_json(path: Path, payload) -> None:
    """Writes ``payload`` to a temporary of its own beside ``path`` (per process and thread), syncs it, then renames it
    over ``path``: a reader (or the next run after a kill) sees the old file or the new one, never a torn one."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{threading.get_ident()}.tmp")
    with open(tmp, "w") as f:
        json.dump(payload, f)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def sha256_of(path: str | os.PathLike) -> str:
    """SHA-256 of a file's bytes, or of a directory's files (each file's relative path and bytes, sorted by path)."""
    path = Path(path)
    digest = hashlib.sha256()
    files = [path] if path.is_file() else sorted(p for p in path.rglob("*") if p.is_file())
    for file in files:
        if path.is_dir():
            digest.update(str(file.relative_to(path)).encode() + b"\0")
        with open(file, "rb") as handle:
            for block in iter(lambda: handle.read(1 << 20), b""):
                digest.update(block)
    return digest.hexdigest()
