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

Hydra itself calls two things a config's own ``hydra`` node names before a stage starts: its callbacks
(``hydra.callbacks.<name>._target_``) and the logging factories of ``hydra.job_logging`` / ``hydra.hydra_logging``
(``()`` and ``class``, which :func:`logging.config.dictConfig` calls). :func:`check_hydra_node` holds them to the same
rule — a Hydra ``Callback`` class, a logging ``Handler``/``Formatter``/``Filter`` class — and the stage recipes run it
before Hydra does (:func:`torchrl_fusion.pipeline.cli.stage_main`).
"""

from __future__ import annotations

import torch
from hydra.utils import get_object

from torchrl_fusion._checks import builds
from torchrl_fusion.pipeline.config import ConfigError

__all__ = ["NESTED_RESULTS", "check_hydra_node", "check_targets"]

NESTED_RESULTS = (torch.Tensor, torch.nn.Module)
"""What a nested ``_target_`` may build besides its slot's type."""


def _name(kinds) -> str:
    return " or ".join(kind.__name__ for kind in kinds)


def _resolve(path, where: str, kinds: tuple):
    """The object ``path`` names, imported (not called), if it builds ``kinds``; else a ``ConfigError``."""
    if not isinstance(path, str):
        raise ConfigError(f"{where} must be an import path string, got {path!r}.")
    try:
        target = get_object(path.removeprefix("ext://"))
    except Exception as err:  # ImportError, AttributeError, ValueError …
        raise ConfigError(f"{where}: cannot import {path!r}: {' '.join(str(err).split())[:300]}") from None
    if not builds(target, kinds):
        raise ConfigError(
            f"{where}: {path!r} is not allowed here. A _target_ must be a class deriving from "
            f"{_name(kinds)}, or a Python function annotated to return one (def f(...) -> "
            f"{kinds[0].__name__}); nothing else is called from a config."
        )
    return target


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
                _resolve(value["_target_"], where, allowed)
            for key, child in value.items():
                if key != "_target_":
                    visit(child, f"{where}.{key}", (*kinds, *NESTED_RESULTS))
        elif isinstance(value, (list, tuple)):
            for i, child in enumerate(value):
                visit(child, f"{where}[{i}]", (*kinds, *NESTED_RESULTS))

    visit(node, what, tuple(kinds))


def check_hydra_node(hydra: dict | None) -> None:
    """Refuses (``ConfigError``) what Hydra would call from a composed config's ``hydra`` node that is not what that
    place builds, before Hydra calls it: a callback that is not a Hydra ``Callback`` class (nested ``_target_`` entries
    as in :func:`check_targets`), a logging ``()`` factory or ``class`` that is not a logging ``Handler``,
    ``Formatter`` or ``Filter`` class.

    Args:
        hydra (dict or None): the ``hydra`` node, resolved (``OmegaConf.to_container(..., resolve=True)``).

    Examples:
        >>> check_hydra_node({"callbacks": {"log": {"_target_": "hydra.experimental.callbacks.LogJobReturnCallback"}}})
        >>> check_hydra_node({"job_logging": {"version": 1, "handlers": {"x": {"()": "builtins.open", "file": "f"}}}})
        Traceback (most recent call last):
            ...
        torchrl_fusion.pipeline.config.ConfigError: hydra.job_logging.handlers.x.(): 'builtins.open' is not allowed here...
    """
    import logging

    from hydra.experimental.callback import Callback

    hydra = hydra or {}
    for name, callback in (hydra.get("callbacks") or {}).items():
        check_targets(callback, f"hydra.callbacks.{name}", (Callback,))
        if isinstance(callback, dict) and "_target_" not in callback:
            raise ConfigError(f"hydra.callbacks.{name} names no _target_ (a Hydra Callback class).")
    factories = (logging.Handler, logging.Formatter, logging.Filter)

    def visit(value, where: str) -> None:
        if isinstance(value, dict):
            for key in ("()", "class"):
                if key in value:
                    _resolve(value[key], f"{where}.{key}", factories)
            for key, child in value.items():
                visit(child, f"{where}.{key}")
        elif isinstance(value, (list, tuple)):
            for i, child in enumerate(value):
                visit(child, f"{where}[{i}]")

    for section in ("job_logging", "hydra_logging"):
        visit(hydra.get(section), f"hydra.{section}")
