"""A task policy trained elsewhere: its weights loaded into the task actor, without running any of its code."""

from __future__ import annotations

import os
from pathlib import Path

import torch
from tensordict import TensorDict
from torch import nn

from torchrl_fusion._io import sha256_of
from torchrl_fusion.data.storage_files import _open_memmaps, torchrl_memmap_fields

__all__ = ["load_policy_weights", "policy_sha256"]


def policy_sha256(path: str | os.PathLike) -> str:
    """SHA-256 of a weights file, or of a directory's files (:func:`~torchrl_fusion._io.sha256_of`)."""
    if not Path(path).exists():
        raise FileNotFoundError(f"no task policy at {path}.")
    return sha256_of(path)


def _memmap_params(path: Path) -> dict[str, torch.Tensor]:
    """The parameters and buffers ``TensorDict.from_module(module).memmap(path)`` wrote, as a state dict."""
    foreign = sorted(
        str(p.relative_to(path)) for p in path.rglob("*") if p.is_file() and p.suffix not in (".memmap", ".json")
    )
    if foreign:
        raise ValueError(f"{path} holds {foreign[:3]}: a policy directory is read as memmaps and JSON only.")
    fields, _ = torchrl_memmap_fields(path)
    # tensordict writes a module's parameters with no batch dimension: the meta.json shape is [] and each field
    # keeps its full shape; read each one as a one-element batch and take it out again.
    params = TensorDict()
    for field, spec in fields.items():
        one = _open_memmaps(path, {field: {"dtype": spec["dtype"], "shape": spec["shape"]}}, 1, path / "meta.json")
        params.set(tuple(field.split("/")), one.get(tuple(field.split("/")))[0].clone())
    return {".".join(key): value for key, value in params.items(True, True)}


def load_policy_weights(actor: nn.Module, path: str | os.PathLike) -> str:
    """Loads a trained policy's weights into ``actor`` (the task ``QValueActor``) and returns their SHA-256.

    ``path`` is a state dict saved with ``torch.save`` (read with ``weights_only=True``: tensors and containers
    only, never code) — of the whole ``QValueActor`` or of its Q-network alone — or a directory written by
    ``TensorDict.from_module(actor).memmap(path)`` (memmaps and JSON). Every parameter must match by name and
    shape: an error lists what is missing, extra or of another shape.

    Examples:
        >>> import tempfile
        >>> from torchrl.data import Categorical
        >>> from torchrl.modules import QValueActor
        >>> actor = QValueActor(torch.nn.Linear(4, 2), in_keys=["observation"], spec=Categorical(2))
        >>> path = Path(tempfile.mkdtemp()) / "dqn.pt"
        >>> torch.save(actor.state_dict(), path)
        >>> len(load_policy_weights(actor, path))
        64
    """
    path = Path(path)
    digest = policy_sha256(path)
    if path.is_dir():
        if not (path / "meta.json").exists():
            raise FileNotFoundError(f"{path} is a directory without meta.json: not a TensorDict.memmap of a policy.")
        state = _memmap_params(path)
    else:
        try:
            state = torch.load(path, map_location="cpu", weights_only=True)
        except Exception as err:
            reason = " ".join(str(err).split())[:200]
            raise ValueError(
                f"{path} is not a state dict of tensors (read with weights_only=True; {type(err).__name__}: "
                f"{reason}). Save the policy with torch.save(actor.state_dict(), path)."
            ) from None
    if not isinstance(state, dict) or not all(isinstance(v, torch.Tensor) for v in state.values()):
        raise ValueError(f"{path} does not hold a state dict (names to tensors).")
    network = _q_network(actor)
    for module in (actor, network):
        expected = module.state_dict()
        if set(state) == set(expected):
            shapes = [k for k in expected if tuple(expected[k].shape) != tuple(state[k].shape)]
            if shapes:
                raise ValueError(
                    f"{path}: {shapes[:3]} have shapes {[tuple(state[k].shape) for k in shapes[:3]]}, the task "
                    f"network {[tuple(expected[k].shape) for k in shapes[:3]]} (set task.network or task.hidden)."
                )
            module.load_state_dict(state)
            return digest
    expected = network.state_dict()
    missing, extra = sorted(set(expected) - set(state)), sorted(set(state) - set(expected))
    raise ValueError(
        f"{path} does not fit the task network: missing {missing[:4]}, unexpected {extra[:4]} (a QValueActor's "
        f"state dict or its network's is read; set task.network to the architecture the policy was trained with)."
    )


def _q_network(actor: nn.Module) -> nn.Module:
    """The Q-network inside a torchrl ``QValueActor`` (its first module's module), else ``actor`` itself."""
    try:
        return actor.module[0].module
    except (AttributeError, IndexError, TypeError):
        return actor
