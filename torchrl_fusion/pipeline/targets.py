"""The configs' trust boundary: what a ``_target_`` may name, checked before anything is called.

A config (a YAML a colleague sent, a run directory's ``config_*.yaml``) may name callables by import path for the
plug-in slots — ``env.registration``, ``task.network``, ``task.shaping``, ``intent.features``, ``intent.loss``,
``intent.wish``, ``fusion.operator``. Hydra's ``instantiate`` would call whatever such a path names
(``builtins.open`` truncating a file, ``torch.load`` running a pickle) before its result could be looked at. So every
``_target_`` of a node, nested ones included, is resolved first and must be

- a **class** that is a subclass of what the slot builds (an :class:`~torchrl_fusion.envs.EnvRegistration`, a
  ``LossModule``/``nn.Module``, a :class:`~torchrl_fusion.modules.FusionOperator` …), or
- a **Python function whose return annotation** is such a class (``def cartpole(...) -> EnvRegistration``).

Inside a node, a nested ``_target_`` may also build a tensor or a module (a shaping term, a featuriser's network).
Builtins, C functions and unannotated functions are refused, with a message saying what to annotate. Importing the
module a path names still runs that module's top-level code: name modules you trust.
"""

from __future__ import annotations

import torch
from hydra.utils import get_object

from torchrl_fusion._checks import builds
from torchrl_fusion.pipeline.config import ConfigError

__all__ = ["NESTED_RESULTS", "check_targets"]

NESTED_RESULTS = (torch.Tensor, torch.nn.Module)
"""What a nested ``_target_`` may build besides its slot's type."""


def _name(kinds) -> str:
    return " or ".join(kind.__name__ for kind in kinds)


def check_targets(node, what: str, kinds: tuple) -> None:
    """Refuses (``ConfigError``) a ``_target_`` in ``node``, at any depth, that does not build ``kinds`` (nested:
    ``kinds`` or :data:`NESTED_RESULTS`), before any is called.

    Args:
        node: the config node (a dict, possibly with nested nodes and lists).
        what (str): the setting, for the message (``"intent.wish"``).
        kinds (tuple of type): what the node's own ``_target_`` must build.
    """

    def visit(value, where: str, allowed: tuple) -> None:
        if isinstance(value, dict):
            if "_target_" in value:
                path = value["_target_"]
                if not isinstance(path, str):
                    raise ConfigError(f"{where}._target_ must be an import path string, got {path!r}.")
                try:
                    target = get_object(path)
                except Exception as err:  # ImportError, AttributeError, ValueError …
                    raise ConfigError(f"{where}: cannot import {path!r}: {' '.join(str(err).split())[:300]}") from None
                if not builds(target, allowed):
                    raise ConfigError(
                        f"{where}: {path!r} is not allowed here. A _target_ must be a class deriving from "
                        f"{_name(allowed)}, or a Python function annotated to return one (def f(...) -> "
                        f"{allowed[0].__name__}); nothing else is called from a config."
                    )
            for key, child in value.items():
                if key != "_target_":
                    visit(child, f"{where}.{key}", (*kinds, *NESTED_RESULTS))
        elif isinstance(value, (list, tuple)):
            for i, child in enumerate(value):
                visit(child, f"{where}[{i}]", (*kinds, *NESTED_RESULTS))

    visit(node, what, tuple(kinds))
