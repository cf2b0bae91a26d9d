"""The labelling app for a run directory, from the pipeline's config (``recipes/label.py``)."""

from __future__ import annotations

import itertools
from pathlib import Path

import torch

from torchrl_fusion.labelling.active_order import ActiveOrder
from torchrl_fusion.labelling.app import LOCAL_HOSTS, make_app
from torchrl_fusion.labelling.labels import (
    COMPARISONS_FILE,
    SCORES_FILE,
    LabelsDamaged,
    LabelStore,
    labelling_queue,
    pair_queue,
)
from torchrl_fusion.pipeline.active import rank_by_disagreement
from torchrl_fusion.pipeline.cli import Stage
from torchrl_fusion.pipeline.config import DEFAULT_PAIRS, ConfigError, episodes_to_label
from torchrl_fusion.pipeline.factories import registration
from torchrl_fusion.pipeline.intent import load_vae
from torchrl_fusion.pipeline.run import RunDirectory
from torchrl_fusion.pipeline.wishes import make_wish, wish_name

__all__ = ["allowed_hosts", "build_labelling", "serve_labelling"]


def allowed_hosts(label: dict) -> list[str]:
    """The ``Host`` names the app answers to: ``label.allowed_hosts``, else the loopback names for a loopback
    ``label.host`` and the host itself otherwise."""
    if label.get("allowed_hosts"):
        return list(label["allowed_hosts"])
    host = label["host"]
    return list(LOCAL_HOSTS) if host in (*LOCAL_HOSTS, "::1") else [host]


def build_labelling(config: dict):
    """``(app, store)`` for ``config``'s run: the queue is the intent stage's draw (``intent.seed``, ``label.episodes``
    or ``intent.episodes`` long) from the run's trajectory storage (its own or an inherited run's, read only); the
    scores go to ``run.dir/labels/`` — ``scores.json`` there is the file to give ``intent.score_file``.

    With ``intent.feedback=pairwise`` the queue holds ``intent.pairs`` (null:
    :data:`~torchrl_fusion.pipeline.config.DEFAULT_PAIRS`) pairs among those episodes (:func:`pair_queue`), the page
    shows the two side by side, and the answers go to ``comparisons.json`` — the file to give ``intent.pair_file``."""
    run = RunDirectory(config)
    storage = run.open_trajectories()
    reg = registration(config)
    if reg.render is None:
        raise ValueError(
            f"the {reg.name!r} registration has no render function: the app cannot draw its episodes "
            f"(give EnvRegistration(render=...) a steps → [T, H, W, 3] uint8 frames function)."
        )
    label, intent = config["label"], config["intent"]
    asked = label["episodes"] or intent["episodes"]
    count = min(asked, len(storage)) if isinstance(asked, int) else episodes_to_label(asked, len(storage))
    feedback = intent["feedback"]
    if label["order"] == "active" and feedback == "pairwise":
        raise ConfigError("label.order=active ranks episodes to score; pairwise comparisons keep the draw order.")
    if feedback == "pairwise":
        if count < 2:
            raise ConfigError(
                f"pairwise labelling compares two episodes: label.episodes / intent.episodes gives {count}."
            )
        queue = pair_queue(storage.episode_ids, count, intent["pairs"] or DEFAULT_PAIRS, intent["seed"])
    else:
        queue = labelling_queue(storage.episode_ids, count, intent["seed"])
    store = LabelStore(
        run.path / "labels",
        queue,
        (label["score_min"], label["score_max"]),
        binary=feedback == "binary",
        pairwise=feedback == "pairwise",
    )
    try:
        store.labels()  # a damaged labels.json is refused here, naming the file, rather than at the first request
    except LabelsDamaged as err:
        raise ConfigError(str(err)) from None
    order = ActiveOrder(store, _ranking(config, storage), label["refit_every"]) if label["order"] == "active" else None
    title = f"{reg.name}: {wish_name(config)} ({intent['feedback']} feedback) — {run.path}"
    wish = make_wish(config)
    described = wish.describe() if hasattr(wish, "describe") else repr(wish)
    if feedback == "pairwise":
        written = Path(store.directory) / COMPARISONS_FILE
        next_command = (
            f"python recipes/train_intent.py run.dir={run.path} intent.feedback=pairwise intent.pair_file={written}"
        )
    else:
        written = Path(store.directory) / SCORES_FILE
        next_command = f"python recipes/train_intent.py run.dir={run.path} intent.score_file={written}"
    app = make_app(
        storage,
        store,
        reg.render,
        title=title,
        max_frames=label["max_frames"],
        allowed_hosts=allowed_hosts(label),
        next_command=next_command,
        wish=f"{wish_name(config)}: {described}",
        order=order,
    )
    return app, store


def _ranking(config: dict, storage):
    """``label.order=active``'s ranking: :func:`~torchrl_fusion.pipeline.active.rank_by_disagreement` with the run's
    intent settings (its VAE for pixels), each ranking seeded by ``intent.seed`` and its count."""
    vae, count = load_vae(config), itertools.count()

    def rank(scores: dict, unscored: list) -> list:
        generator = torch.Generator().manual_seed(config["intent"]["seed"] * 1000 + next(count))
        return rank_by_disagreement(config, storage, scores, unscored, generator, vae=vae)

    return rank


def serve_labelling(config: dict) -> None:
    """Serves the app on ``label.host:label.port`` until interrupted (one server per run directory)."""
    import uvicorn

    app, store = build_labelling(config)
    run = RunDirectory(config)
    if store.pairwise:
        what, key, written = "pairs of episodes", "intent.pair_file", Path(store.directory) / COMPARISONS_FILE
    else:
        what, key, written = "episodes", "intent.score_file", Path(store.directory) / SCORES_FILE
    with run.lock("label"):
        print(
            f"[label] {len(store.queue)} {what} queued; answers go to {written} (train with {key}={written}); "
            f"open http://{config['label']['host']}:{config['label']['port']}/",
            flush=True,
        )
        uvicorn.run(app, host=config["label"]["host"], port=config["label"]["port"], log_level="warning")


def _served(config: dict, result) -> None:
    """The server's own lines said everything (where the scores went, how to train on them)."""


LABEL = Stage("label", serve_labelling, report=_served, reads_episodes=True)
"""The labelling app as a recipe's stage (``recipes/label.py``, ``python -m torchrl_fusion label``)."""
