"""Hydra and OmegaConf errors as the one line a user reads: the messages of the chain, and for an unknown key the
nearest keys of its section."""

from __future__ import annotations

import dataclasses
import difflib

from omegaconf.errors import ConfigAttributeError, ConfigKeyError

__all__ = ["key_error_in", "nearest_keys", "one_line", "unknown_key"]


def one_line(err: BaseException) -> str:
    """Hydra / OmegaConf errors as one line: the messages of the error chain, with the key and the file they name."""
    parts = []
    while err is not None:
        lines = []
        for line in str(err).splitlines():
            line = line.strip()
            if line.startswith("Config search path"):
                break
            if line and "$VALUE" not in line and not line.startswith(("reference_type", "object_type", "To append")):
                lines.append(line.split(" To append to your config")[0])
        text = " ".join(lines)
        if text and text not in parts:
            parts.append(text)
        err = err.__cause__ or err.__context__
    return " — ".join(parts)


def nearest_keys(err: ConfigKeyError | ConfigAttributeError, schema: type) -> tuple[str, str]:
    """``(full_key, hint)`` of an unknown key: the hint names the nearest keys of its section
    (``"; did you mean task.total_frames?"``), or lists the section's keys."""
    full_key = str(getattr(err, "full_key", "") or getattr(err, "key", "") or "")
    section, _, key = full_key.rpartition(".")
    node = schema
    for part in section.split(".") if section else ():
        fields = {f.name: f for f in dataclasses.fields(node)} if dataclasses.is_dataclass(node) else {}
        factory = fields[part].default_factory if part in fields else dataclasses.MISSING
        default = factory() if factory is not dataclasses.MISSING else None
        node = type(default) if dataclasses.is_dataclass(default) else None
        if node is None:
            break
    names = [f.name for f in dataclasses.fields(node)] if node is not None and dataclasses.is_dataclass(node) else []
    close = difflib.get_close_matches(key, names, n=3, cutoff=0.6)
    where = f"{section}." if section else ""
    if close:
        return full_key, f"; did you mean {', '.join(where + c for c in close)}?"
    return full_key, f"; {section or 'the config'} has {names}" if names else ""


def unknown_key(err: ConfigKeyError, schema: type) -> str:
    """``task.total_frame is not a setting; did you mean task.total_frames? ...``"""
    full_key, hint = nearest_keys(err, schema)
    return f"{full_key} is not a setting{hint} (keys added with + are refused: the schema names every key)"


def key_error_in(err: BaseException) -> ConfigKeyError | ConfigAttributeError | None:
    """The unknown-key error in ``err``'s chain (hydra wraps OmegaConf's), or None."""
    while err is not None:
        if isinstance(err, (ConfigKeyError, ConfigAttributeError)):
            return err
        err = err.__cause__ or err.__context__
    return None
