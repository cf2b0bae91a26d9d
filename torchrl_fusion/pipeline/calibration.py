"""The fusion settings a run evaluates with: explicit ones from the config, the rest calibrated from the stored data.

``fusion.calibrate: true`` (the default): every null of ``fusion.{t_task, t_min, t_max, eta, slope}`` is chosen by
:func:`~torchrl_fusion.calibration.calibrate_fusion` on the episodes the intent stage labelled (the same draw, the same
scores) under the run's task and intent checkpoints; no environment is stepped. The choice and everything it measured go
to ``run.dir/calibration.json``, which later evaluations reuse while its inputs (the two checkpoints' SHA-256, the intent
section, the rules) are unchanged, so a run directory published without its trajectory storage still evaluates.
``fusion.calibrate: false``: a null setting is the paper's (:data:`~torchrl_fusion.pipeline.config.PAPER_FUSION`).
"""

from __future__ import annotations

import copy
import hashlib
import json
import os
import time
from pathlib import Path

import torch

from torchrl_fusion.calibration import FusionCalibration, calibrate_fusion
from torchrl_fusion.pipeline.config import FUSION_SETTINGS, PAPER_FUSION, ConfigError, episodes_to_label
from torchrl_fusion.pipeline.factories import intent_window, registration

__all__ = ["CALIBRATION_FILE", "calibrate_run", "resolve_fusion"]

CALIBRATION_FILE = "calibration.json"


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _inputs(config: dict, run) -> dict:
    """What a calibration depends on: the checkpoints it reads and the labelling that picks its episodes."""
    inputs = {}
    for stage in ("task", "intent"):
        path = run.find_checkpoint(stage)
        if path is None:
            raise FileNotFoundError(f"fusion.calibrate needs the {stage!r} checkpoint (run train_{stage} first).")
        inputs[f"{stage}_sha256"] = _sha256(path)
    inputs["rules"] = config["fusion"]["calibration"]
    inputs["intent"] = {k: v for k, v in config["intent"].items() if k not in ("updates", "resume", "checkpoint_every")}
    window = intent_window(config)
    if window is not None:  # only then: calibrations of whole-episode runs keep their inputs
        inputs["intent_window"] = window
    return json.loads(json.dumps(inputs))  # as it reads back from calibration.json


def _read_cached(run, inputs: dict) -> dict | None:
    """A ``calibration.json`` of this run (or an inherited one) computed from the same inputs, else None."""
    for root in (run.path, *run.inherit):
        path = root / CALIBRATION_FILE
        if path.exists():
            try:
                saved = json.loads(path.read_text())
            except (OSError, ValueError):
                continue  # unreadable: recompute (and rewrite it below)
            if isinstance(saved, dict) and saved.get("inputs") == inputs:
                return saved
    return None


def calibrate_run(config: dict) -> dict:
    """The calibration of ``config``'s run: read from ``calibration.json`` when its inputs match, else computed.

    Returns the JSON payload: ``settings`` (the five values), ``measured``, ``rules``, ``inputs``, ``seconds``.

    Raises:
        FileNotFoundError: a checkpoint is missing, or the trajectory storage is missing and no matching
            ``calibration.json`` exists (the message says how to proceed).
    """
    from torchrl_fusion.pipeline.intent import label_episodes, load_intent_model
    from torchrl_fusion.pipeline.run import RunDirectory
    from torchrl_fusion.pipeline.task import load_task_actor

    run = RunDirectory(config)
    inputs = _inputs(config, run)
    cached = _read_cached(run, inputs)
    if cached is not None:
        return cached
    if not (run.trajectories / "trajectories.json").exists():
        raise FileNotFoundError(
            f"fusion.calibrate needs the stored trajectories (looked in {run.trajectories}) or a calibration.json computed "
            f"from this run's checkpoints; regenerate the task run's storage, or give every fusion setting "
            f"(fusion.t_task, t_min, t_max, eta, slope) explicitly."
        )
    started = time.perf_counter()
    storage = run.open_trajectories()
    generator = torch.Generator().manual_seed(config["intent"]["seed"])
    # The intent stage's own draw and scores (capped at the storage's size: a regenerated storage may hold fewer).
    asked = config["intent"]["episodes"]
    drawn = min(asked, len(storage)) if isinstance(asked, int) else episodes_to_label(asked, len(storage))
    episodes = label_episodes({**config, "intent": {**config["intent"], "episodes": drawn}}, storage, generator)
    task_actor = load_task_actor(config)
    intent = load_intent_model(config)
    calibration: FusionCalibration = calibrate_fusion(
        episodes,
        task_actor.module[0],
        intent,
        action_space=registration(config).action_space,
        intent_window=intent_window(config),
        **config["fusion"]["calibration"],
    )
    payload = {
        "settings": calibration.fusion_settings(),
        "measured": calibration.measured,
        "rules": calibration.rules,
        "inputs": inputs,
        "storage": {"path": str(run.trajectories), "episodes": len(storage), "steps": storage.num_steps},
        "seconds": round(time.perf_counter() - started, 2),
    }
    path = run.path / CALIBRATION_FILE
    tmp = path.with_suffix(f".json.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(payload, indent=2))
    os.replace(tmp, path)
    return payload


def resolve_fusion(config: dict) -> tuple[dict, dict]:
    """``config`` with every null fusion setting filled in, and where each value came from.

    Returns:
        ``(config, sources)``: a copy of ``config`` whose ``fusion`` section holds numbers only, and
        ``{"settings": {name: "explicit" | "calibrated" | "paper"}, "calibration": payload or None}``.

    Raises:
        ConfigError: the resolved ``t_min`` exceeds ``t_max`` (an explicit one against a calibrated one).
    """
    fusion = config["fusion"]
    missing = [name for name in FUSION_SETTINGS if fusion[name] is None]
    sources = {name: "explicit" for name in FUSION_SETTINGS if name not in missing}
    calibration = None
    values = {}
    if missing and fusion["calibrate"]:
        calibration = calibrate_run(config)
        values = calibration["settings"]
        sources.update({name: "calibrated" for name in missing})
    elif missing:
        values = PAPER_FUSION
        sources.update({name: "paper" for name in missing})
    resolved = copy.deepcopy(config)
    for name in missing:
        resolved["fusion"][name] = float(values[name])
    settings = resolved["fusion"]
    if "dynamic" in config["evaluate"]["methods"] and settings["t_min"] > settings["t_max"]:
        raise ConfigError(
            f"fusion.t_min = {settings['t_min']:.4g} ({sources['t_min']}) exceeds fusion.t_max = "
            f"{settings['t_max']:.4g} ({sources['t_max']}); give both, or neither."
        )
    return resolved, {"settings": {name: sources[name] for name in FUSION_SETTINGS}, "calibration": calibration}
