"""The files of a trajectory storage on disk: its JSON index, the memmaps it lists, their checksums, and the index of
the first format (torchrl's own metadata), read without unpickling anything."""

from __future__ import annotations

import json
import zlib
from pathlib import Path

import torch
from tensordict import MemoryMappedTensor, TensorDict, TensorDictBase

__all__: list[str] = []  # package-internal: torchrl_fusion.data.trajectories reads and writes through these

EPISODE_KEY = "episode_id"
STEP_KEY = "step"
INFO_FILE = "trajectories.json"


def _read_json(path: Path):
    try:
        return json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise ValueError(
            f"{path} is not valid JSON ({err}); the storage writes it atomically, so it was damaged or "
            f"edited outside torchrl_fusion."
        ) from None


def _count(index: dict, key: str, where: Path, minimum: int = 0) -> int:
    value = index.get(key)
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ValueError(f"{where}: {key!r} must be an integer >= {minimum}, got {value!r}.")
    return value


def _field_file(root: Path, field: str, where: Path) -> Path:
    parts = field.split("/")
    if any(not part or part.startswith(".") for part in parts):
        raise ValueError(f"{where}: {field!r} is not a storage field name.")
    return root.joinpath(*parts[:-1], parts[-1] + ".memmap")


def _field_dtype(name, where: Path) -> torch.dtype:
    dtype = getattr(torch, str(name).removeprefix("torch."), None)
    if not isinstance(dtype, torch.dtype):
        raise ValueError(f"{where}: {name!r} is not a torch dtype.")
    return dtype


def _checksum(tensor: torch.Tensor) -> str:
    """CRC-32 of a tensor's bytes (its dtype's layout, row-major), as 8 hex digits."""
    return format(zlib.crc32(tensor.contiguous().reshape(-1).view(torch.uint8).numpy()), "08x")


def _segment_checksums(steps: TensorDictBase, fields) -> dict[str, str]:
    return {field: _checksum(steps.get(tuple(field.split("/")))) for field in fields}


def _open_memmaps(root: Path, fields, max_steps: int, where: Path) -> TensorDict:
    """The committed fields' memmaps as one ``[max_steps]`` TensorDict, each file's size checked first."""
    if not isinstance(fields, dict) or not fields:
        raise ValueError(f"{where}: the index commits steps but lists no fields.")
    steps = TensorDict(batch_size=[max_steps])
    for field, spec in fields.items():
        file = _field_file(root, field, where)
        dtype = _field_dtype(spec.get("dtype"), where)
        shape = torch.Size([max_steps, *spec.get("shape", [])])
        expected = shape.numel() * dtype.itemsize
        if not file.exists():
            raise FileNotFoundError(
                f"the trajectory storage is damaged: {file} is missing (the index {where} lists it)."
            )
        size = file.stat().st_size
        if size != expected:
            raise ValueError(
                f"the trajectory storage is damaged: {file} has {size} bytes, but {tuple(shape)} {dtype} "
                f"(the index {where}) takes {expected}{' — truncated' if size < expected else ''}."
            )
        steps.set(tuple(field.split("/")), MemoryMappedTensor.from_filename(file, dtype, shape))
    return steps


def _legacy_index(path: Path, info: dict) -> dict:
    """The index of a format-1 storage, read from torchrl's JSON metadata (``storage_metadata.json``, ``meta.json``)."""
    root = path / "storage"
    if not (root / "storage_metadata.json").exists():
        return {"format": 1, "max_steps": info.get("max_steps"), "num_steps": 0, "num_episodes": 0, "fields": None}
    num_steps = _read_json(root / "storage_metadata.json").get("len")
    fields = {}

    def visit(folder: Path, prefix: str) -> None:
        for key, entry in _read_json(folder / "meta.json").items():
            if isinstance(entry, dict) and entry.get("type") == "TensorDict":
                visit(folder / key, f"{prefix}{key}/")
            elif isinstance(entry, dict) and "dtype" in entry:
                fields[prefix + key] = {"dtype": entry["dtype"], "shape": list(entry["shape"][1:])}

    visit(root, "")
    episode_ids = _open_memmaps(
        root, {EPISODE_KEY: fields.get(EPISODE_KEY, {})}, info.get("max_steps"), path / INFO_FILE
    ).get(EPISODE_KEY)[:num_steps]
    num_episodes = int(episode_ids[-1]) + 1 if num_steps else 0
    return {
        "format": 1,
        "max_steps": info.get("max_steps"),
        "num_steps": num_steps,
        "num_episodes": num_episodes,
        "fields": fields,
    }
