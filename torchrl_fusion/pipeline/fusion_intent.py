"""What the fusion of a run reads from its stored data: the intent stage's labelled episodes (the calibration's
inputs) and the intent action values the fusion fuses (``fusion.intent_values``) — the trained intent model's, or
their continuation under the task policy, fitted once and kept as a checkpoint."""

from __future__ import annotations

import copy
import json
import time

import torch

from torchrl_fusion._io import sha256_of
from torchrl_fusion.calibration import ContinuationIntent, fit_continuation_intent
from torchrl_fusion.pipeline.active import chosen_episodes
from torchrl_fusion.pipeline.config import episodes_to_label
from torchrl_fusion.pipeline.factories import registration
from torchrl_fusion.pipeline.fusion_settings import intent_window
from torchrl_fusion.pipeline.intent import label_episodes, load_intent_model
from torchrl_fusion.pipeline.run import RunDirectory, load_state_dict_checked
from torchrl_fusion.pipeline.task import load_task_actor

__all__ = ["CONTINUATION_STAGE", "calibration_inputs", "intent_module_for", "load_fusion_intent"]


def calibration_inputs(config: dict, fusion_intent: bool = True):
    """What a calibration of ``config``'s run reads: ``(storage, episodes, task_module, intent_module)`` — the intent
    stage's own draw of stored episodes with its scores (capped at the storage's size: a regenerated storage may hold
    fewer), the task's Q-network module and the intent module the fusion reads (:func:`load_fusion_intent`; with
    ``fusion_intent=False`` the trained intent model itself)."""

    storage = RunDirectory(config).open_trajectories()
    generator = torch.Generator().manual_seed(config["intent"]["seed"])
    asked = config["intent"]["episodes"]
    drawn = min(asked, len(storage)) if isinstance(asked, int) else episodes_to_label(asked, len(storage))
    active = config["intent"].get("active") is not None  # {}: active selection with its defaults
    choice = RunDirectory(config).load_trained("intent").get("active_choice") if active else None
    if choice is not None:  # the episodes active selection chose for the intent model, as they were scored
        episodes = chosen_episodes(choice, storage, config["intent"]["snippet_length"])
    else:
        episodes = label_episodes({**config, "intent": {**config["intent"], "episodes": drawn}}, storage, generator)
    task_module, intent = load_task_actor(config).module[0], load_intent_model(config)
    if fusion_intent and config["fusion"]["intent_values"] != "auto":  # auto: the trained model, the front compares
        intent = load_fusion_intent(config, (episodes, task_module, intent))
    return storage, episodes, task_module, intent


CONTINUATION_STAGE = "intent_continuation"


def _continuation_inputs(config: dict, run) -> dict:
    """What the continuation values depend on: the two checkpoints, the discount, the fit, the intent's windows."""
    return {
        "task_sha256": sha256_of(run.find_checkpoint("task")),
        "intent_sha256": sha256_of(run.find_checkpoint("intent")),
        "gamma": float(config["task"]["gamma"]),
        "updates": int(config["fusion"]["continuation_updates"]),
        "intent_window": intent_window(config),
    }


def load_fusion_intent(config: dict, stored: tuple | None = None, values: str | None = None):
    """The intent module the fusion reads (``fusion.intent_values``): the trained intent model (``"rudder"``), or its
    values under the task policy's continuation (``"task_continuation"``,
    :func:`~torchrl_fusion.calibration.fit_continuation_intent`), read from ``checkpoints/intent_continuation.pt``
    while its inputs (both checkpoints' SHA-256, ``task.gamma``, ``fusion.continuation_updates``, the intent window)
    are unchanged, else fitted on the intent stage's labelled episodes and saved there (no environment step).

    Args:
        config (dict): a validated config; ``fusion.intent_values: auto`` is resolved first
            (:func:`resolve_fusion`), or ``values`` named.
        stored (tuple, optional): ``(episodes, task_module, intent_model)`` already loaded (the calibration's).
        values (str, optional): ``"rudder"`` or ``"task_continuation"`` instead of ``fusion.intent_values``.
    """

    values = config["fusion"]["intent_values"] if values is None else values
    if values == "auto":
        raise ValueError(
            "fusion.intent_values=auto names no module until the calibration has chosen one (resolve_fusion)."
        )
    intent = stored[2] if stored is not None else load_intent_model(config)
    if values == "rudder":
        return intent
    run = RunDirectory(config)
    inputs = json.loads(json.dumps(_continuation_inputs(config, run)))
    task_module = stored[1] if stored is not None else load_task_actor(config).module[0]
    if run.find_checkpoint(CONTINUATION_STAGE) is not None:
        saved = run.load_checkpoint(CONTINUATION_STAGE)
        if saved.get("inputs") == inputs:
            module = ContinuationIntent(
                copy.deepcopy(task_module.module), task_module.in_keys, keys=intent.keys, hidden_size=intent.hidden_size
            )
            load_state_dict_checked(module, saved["model"], CONTINUATION_STAGE)
            return module
    if stored is None:
        _, episodes, task_module, intent = calibration_inputs(config, fusion_intent=False)
    else:
        episodes = stored[0]
    started = time.perf_counter()
    module = fit_continuation_intent(
        episodes,
        task_module,
        intent,
        gamma=config["task"]["gamma"],
        action_space=registration(config).action_space,
        intent_window=intent_window(config),
        updates=config["fusion"]["continuation_updates"],
    )
    run.save_checkpoint(CONTINUATION_STAGE, {"model": module.state_dict(), "inputs": inputs})
    print(
        f"[fusion] intent values under the task policy's continuation fitted on {episodes.shape[0]} stored episodes "
        f"in {time.perf_counter() - started:.0f} s; saved to {run.checkpoint_path(CONTINUATION_STAGE)}"
    )
    return module


TRAINED_INTENT_METHODS = ("dqn", "rudder", "morl")
"""The methods whose actor reads the trained intent model whatever ``fusion.intent_values`` says: RUDDER as a policy
is the paper's baseline, and DQN and MORL only carry ``g`` beside their own Q-network."""


def intent_module_for(config: dict, method: str):
    """The intent module ``method``'s fused actor reads: the trained intent model for :data:`TRAINED_INTENT_METHODS`,
    the fusion's intent values (:func:`load_fusion_intent`) for the others.

    Args:
        config (dict): a config whose fusion settings are resolved
            (:func:`~torchrl_fusion.pipeline.calibration.resolve_fusion`; ``intent_values: auto`` is then a choice).
        method (str): a method of :data:`~torchrl_fusion.pipeline.config.METHODS`.
    """
    return load_intent_model(config) if method in TRAINED_INTENT_METHODS else load_fusion_intent(config)
