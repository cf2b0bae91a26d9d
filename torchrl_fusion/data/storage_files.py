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


def torchrl_memmap_fields(root: Path) -> tuple[dict[str, dict], int]:
    """The leaves of a TensorDict that tensordict's ``memmap`` wrote at ``root`` (as torchrl's memmap storages and
    ``ReplayBuffer.dumps`` lay them out), from its ``meta.json`` files only: ``field → {"dtype", "shape"}`` (the
    shape without the batch dimensions) and the leading (capacity) dimension (1 for a TensorDict without batch
    dimensions, e.g. a module's parameters).

    An entry that is neither a tensor nor a plain ``TensorDict`` (non-tensor data, a tensorclass, a nested tensor:
    what tensordict may pickle or import to rebuild) is refused with an error naming it: nothing is unpickled.
    """
    fields: dict[str, dict] = {}
    top = _read_json(root / "meta.json")
    if not isinstance(top, dict) or not isinstance(top.get("shape"), list) or len(top["shape"]) > 1:
        raise ValueError(f"{root / 'meta.json'} does not describe a memory-mapped TensorDict of at most 1 batch dim.")
    batch_dims = len(top["shape"])

    def visit(folder: Path, prefix: str, meta: dict) -> None:
        kind = meta.get("_type", "")
        if kind and "tensordict._td.TensorDict" not in kind:
            raise ValueError(
                f"{folder / 'meta.json'} holds a {kind} (not a plain TensorDict); rebuilding it would import or "
                f"unpickle code, so it is not read."
            )
        for key, entry in meta.items():
            if key in ("shape", "device", "_type") or not isinstance(entry, dict):
                continue
            if entry.get("type") == "TensorDict":
                visit(folder / key, f"{prefix}{key}/", _read_json(folder / key / "meta.json"))
            elif "dtype" in entry and "shape" in entry and not entry.get("is_nested", False):
                fields[prefix + key] = {"dtype": entry["dtype"], "shape": list(entry["shape"][batch_dims:])}
            else:
                raise ValueError(
                    f"{folder / 'meta.json'}: the entry {prefix + key!r} is not a tensor (type "
                    f"{entry.get('type', entry.get('_type', '?'))}); only tensors are read, nothing is unpickled."
                )

    visit(root, "", top)
    return fields, int(top["shape"][0]) if batch_dims else 1
