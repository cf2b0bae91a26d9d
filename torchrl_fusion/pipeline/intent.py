"""Stages 2 and 3: the VAE (pixels only) and the intent model, trained from stored episodes only."""

from __future__ import annotations

import math

import torch
from matplotlib.figure import Figure  # no pyplot: no backend or global figure state
from tensordict import TensorDict
from tqdm.auto import tqdm

from torchrl_fusion._io import sha256_of
from torchrl_fusion.data import ScoreFileError, TrajectoryStorage, read_pair_file
from torchrl_fusion.evaluation.statistics import rank_correlation
from torchrl_fusion.feedback import draw_pairs, snippets
from torchrl_fusion.modules import VAE, IntentLSTM
from torchrl_fusion.objectives import HeldOut, OptimConfig, VAELoss, held_out_loss, make_optimizer, optimisation_step
from torchrl_fusion.pipeline.active import active_choice, label_actively
from torchrl_fusion.pipeline.config import DEFAULT_PAIRS, ConfigError, episodes_to_label, user_labels_file
from torchrl_fusion.pipeline.factories import make_intent_loss, make_intent_model, registration, uses_vae
from torchrl_fusion.pipeline.run import RunDirectory, load_state_dict_checked, locked_stage, seed_everything
from torchrl_fusion.pipeline.wishes import keep_scores, make_simulated_human

__all__ = ["train_vae", "train_intent", "load_intent_model", "load_vae", "label_episodes", "label_pairs"]


def _optim_config(section: dict) -> OptimConfig:
    return OptimConfig(lr=section["lr"], weight_decay=section["weight_decay"], grad_clip=section["grad_clip"])


def load_vae(config: dict) -> VAE | None:
    if not uses_vae(config):
        return None
    vae = VAE()
    load_state_dict_checked(vae, RunDirectory(config).load_trained("vae")["vae"], "vae")
    return vae


@locked_stage("vae")
def train_vae(config: dict) -> dict:
    """Trains the VAE on the stored frames (grid pixels); writes ``checkpoints/vae.pt``."""
    vae_cfg = config["vae"]
    seed_everything(config["intent"]["seed"])
    run = RunDirectory(config)
    finished = run.finished("vae", ("vae", "task", "intent"))
    if finished is not None:
        print(f"[train_vae] {finished['from']} already holds the VAE of this config; nothing to do.")
        return finished
    run.save_config("vae")
    storage = run.open_trajectories()
    key = registration(config).probe().observation_key
    frames = storage.buffer.storage[: storage.num_steps][key]
    vae = VAE()
    loss = VAELoss(vae)
    optim = _optim_config(vae_cfg)
    optimizer = make_optimizer(vae.parameters(), optim)
    logger = run.logger("vae")
    generator = torch.Generator().manual_seed(config["intent"]["seed"])
    out = None
    for update in tqdm(range(vae_cfg["updates"]), desc="train_vae", mininterval=2.0):
        index = torch.randint(frames.shape[0], (vae_cfg["batch_size"],), generator=generator)
        out = optimisation_step(
            loss, TensorDict({"pixels": frames[index].clone()}, batch_size=[len(index)]), optimizer, optim
        )
        if update % 50 == 0:
            logger.log_scalar("loss", out["loss"].item(), step=update)
            logger.log_scalar("mse", out["mse"].item(), step=update)
    summary = {"vae_mse": out["mse"].item() if out is not None else float("nan")}
    run.save_checkpoint("vae", {"vae": vae.state_dict(), "summary": summary})
    return summary


def label_episodes(config: dict, storage: TrajectoryStorage, generator: torch.Generator) -> TensorDict:
    """Samples ``intent.episodes`` stored episodes (a count, ``"all"`` or a fraction:
    :func:`~torchrl_fusion.pipeline.config.episodes_to_label`), scores them with the simulated human, and stores the scores.

    With ``intent.snippet_length`` (Pong), each episode contributes one random snippet scored on its own steps.
    With ``intent.score_file``, the scores come from that file instead (a real user's, by episode id; see
    :func:`torchrl_fusion.data.read_score_file`) and only the scored episodes are sampled. With pairwise feedback,
    the compared episodes with their share of comparisons won as score (:func:`label_pairs`). With ``intent.active``,
    the episodes are chosen in rounds by what an ensemble of intent models disagrees on
    (:func:`~torchrl_fusion.pipeline.active.label_actively`) instead of at random.
    """
    intent = config["intent"]
    score_file = intent["score_file"]
    if score_file:  # a real user's scores, keyed by episode id (CSV episode_id,score or JSON {"id": score})
        storage.load_score_file(score_file, name="user")
        count = episodes_to_label(intent["episodes"], len(storage.scores("user")), where=str(score_file))
        episodes = storage.sample_episodes(count, generator=generator, scored="user")
        episodes.set("score", episodes.get("user"))
        return episodes
    if intent["feedback"] == "pairwise":
        return label_pairs(config, storage, generator)[0]
    if intent.get("active") is not None:  # the episodes chosen in rounds by an ensemble's disagreement
        return label_actively(config, storage, generator, load_vae(config))
    human = make_simulated_human(config)
    episodes = storage.sample_episodes(episodes_to_label(intent["episodes"], len(storage)), generator=generator)
    if intent["snippet_length"]:
        episodes = snippets(episodes, intent["snippet_length"], generator=generator)
    score, labelled = human.score(episodes, generator)  # the generator draws the noise, if any
    return keep_scores(config, storage, episodes, score, labelled)


def label_pairs(config: dict, storage: TrajectoryStorage, generator: torch.Generator) -> tuple[TensorDict, TensorDict]:
    """Pairwise feedback: ``intent.pairs`` (null: :data:`~torchrl_fusion.pipeline.config.DEFAULT_PAIRS`) pairs of
    distinct episodes among ``intent.episodes`` drawn (:func:`~torchrl_fusion.feedback.draw_pairs`), answered by the
    simulated user (:meth:`~torchrl_fusion.feedback.SimulatedHuman.compare`) — or, with ``intent.pair_file``, the
    comparisons a person gave (:func:`~torchrl_fusion.data.read_pair_file`, the labelling app's
    ``labels/comparisons.json``), every one of them.

    Returns ``(episodes, pairs)``: the compared episodes ``[K, T]`` with ``"score"``, each one's share of its
    comparisons won (a tie counts half) — the per-episode score the calibration reads —, and the answered pairs
    ``[P, 2, T]`` with ``"preference"`` (``y`` for the first episode, ``1 − y`` for the second), what
    :class:`~torchrl_fusion.objectives.BradleyTerryLoss` learns from.
    """
    intent = config["intent"]
    if intent.get("pair_file"):
        return _pairs_of_file(intent["pair_file"], storage)
    count = intent["pairs"] or DEFAULT_PAIRS
    drawn = storage.sample_episodes(episodes_to_label(intent["episodes"], len(storage)), generator=generator)
    if drawn.shape[0] < 2:
        raise ConfigError(f"intent.feedback=pairwise needs at least 2 episodes to compare; {drawn.shape[0]} drawn.")
    first, second = draw_pairs(drawn.shape[0], count, generator)
    preference, answered = make_simulated_human(config).compare(drawn[first], drawn[second], generator)
    return _compared(drawn, first[answered], second[answered], preference[answered])


def _pairs_of_file(path, storage: TrajectoryStorage) -> tuple[TensorDict, TensorDict]:
    """:func:`label_pairs`'s output for the comparisons of a user's file (its ids checked against the storage)."""
    comparisons = read_pair_file(path)
    if not comparisons:
        raise ConfigError(f"intent.pair_file {path} holds no comparison (label some pairs first).")
    ids = torch.tensor([(first, second) for first, second, _ in comparisons], dtype=torch.long)
    unique, position = torch.unique(ids, return_inverse=True)
    unknown = unique[~torch.isin(unique, storage.episode_ids)]
    if unknown.numel():
        raise ScoreFileError(
            f"{path}: compares episodes {unknown[:5].tolist()} that the trajectory storage does not hold."
        )
    preference = torch.tensor([answer for *_, answer in comparisons], dtype=torch.float32)
    return _compared(storage.episodes(unique), position[:, 0], position[:, 1], preference)


def _compared(drawn: TensorDict, first: torch.Tensor, second: torch.Tensor, preference: torch.Tensor):
    """``(episodes, pairs)`` of :func:`label_pairs` from the answered pairs' positions in ``drawn``."""
    compared = torch.unique(torch.cat([first, second]))
    won = torch.zeros(drawn.shape[0]).index_add_(0, first, preference).index_add_(0, second, 1 - preference)
    played = torch.zeros(drawn.shape[0]).index_add_(0, torch.cat([first, second]), torch.ones(2 * first.numel()))
    remap = torch.full((drawn.shape[0],), -1, dtype=torch.long)
    remap[compared] = torch.arange(compared.numel())
    episodes = drawn[compared]
    episodes.set("score", (won / played.clamp_min(1))[compared].unsqueeze(-1).expand(episodes.shape).clone())
    pairs = episodes.exclude("score")[torch.stack([remap[first], remap[second]], -1)]  # [P, 2, T]
    both = torch.stack([preference, 1 - preference], -1)
    pairs.set("preference", both.unsqueeze(-1).expand(pairs.shape).clone())
    return episodes, pairs


_FEATURISER = "feature_extractor."  # the prefix of the featuriser's entries in the intent model's state dict


def _featuriser_digest(run: RunDirectory) -> str | None:
    vae = run.find_checkpoint("vae")
    return None if vae is None else sha256_of(vae)


def _published_state(model: IntentLSTM) -> dict:
    """The intent model's weights as its checkpoint keeps them: without a frozen featuriser's (the pixel grid's VAE
    encoder: nearly all of its 29 MB), which the VAE checkpoint holds (:func:`load_intent_model` puts them back)."""
    state = model.state_dict()
    if model.featuriser_is_frozen:
        state = {k: v for k, v in state.items() if not k.startswith(_FEATURISER)}
    return state


def load_intent_model(config: dict) -> IntentLSTM:
    """The trained intent model of ``config``'s run, with the VAE it was trained on as its featuriser (if any)."""
    run = RunDirectory(config)
    model = make_intent_model(config, load_vae(config))
    saved = run.load_trained("intent")
    state = saved["model"]
    if model.featuriser_is_frozen and not any(key.startswith(_FEATURISER) for key in state):
        recorded, current = saved.get("featuriser_sha256"), _featuriser_digest(run)
        if recorded != current:
            raise ValueError(
                f"{run.find_checkpoint('intent')} was trained on the features of another VAE (SHA-256 "
                f"{str(recorded)[:12]}…; {run.find_checkpoint('vae')} is {str(current)[:12]}…): train the intent "
                "model again on this VAE (delete the intent checkpoint, then train_intent)."
            )
        featuriser = {key: value for key, value in model.state_dict().items() if key.startswith(_FEATURISER)}
        state = {**featuriser, **state}
    load_state_dict_checked(model, state, "intent")
    return model


def _plot_losses(history: list[dict], path) -> None:
    figure = Figure(figsize=(6, 3.5))
    axis = figure.subplots()
    steps = [h["update"] for h in history]
    for key in ("loss", "loss_main", "loss_continuous", "loss_lookahead"):
        if key in history[0]:
            axis.plot(steps, [h[key] for h in history], label=key)
    axis.set_yscale("log")
    axis.set_xlabel("update")
    axis.set_title("intent model loss")
    axis.legend()
    figure.tight_layout()
    figure.savefig(path, dpi=100)


def _held_out_measure(holdout: HeldOut, loss, held: TensorDict) -> float:
    """What early stopping minimises on the held-out examples: their loss, or minus the rank correlation of the
    model's predicted returns with their scores."""
    if holdout.criterion == "loss":
        return held_out_loss(loss, held)
    predicted = loss.predicted_returns(held)
    rho = rank_correlation(predicted.tolist(), held["score"][:, 0].tolist())
    return float("inf") if math.isnan(rho) else -rho


def _weights(model: torch.nn.Module) -> dict:
    return {key: value.detach().clone() for key, value in model.state_dict().items()}


@locked_stage("intent")
def train_intent(config: dict) -> dict:
    """Labels stored episodes with the simulated human and trains the intent model on them.

    Reads only the trajectory storage (no environment is created). Writes ``checkpoints/intent.pt``,
    ``logs/intent`` and ``intent_loss.png``. Every ``intent.checkpoint_every`` updates it saves its progress
    (weights, optimiser, sampling RNG); started again after a kill it continues from there (``intent.resume``). The loss module is ``intent.loss.target`` (any
    ``LossModule`` taking the model as first argument), so a user's loss plugs in by config. With ``intent.holdout``
    (:class:`~torchrl_fusion.objectives.HeldOut`) a share of the labelled examples is held out of training and the
    weights at the lowest loss on them are published (early stopping; the summary names the update).
    """
    intent = config["intent"]
    seed_everything(intent["seed"])
    run = RunDirectory(config)
    # A user's score or comparison file can change under the same path: with one, the stage always runs.
    finished = None if user_labels_file(intent) else run.finished("intent", ("intent", "task"))
    if finished is not None:
        print(
            f"[train_intent] {finished['from']} already holds the intent model of this config; nothing to do "
            "(intent.resume=false retrains)."
        )
        return finished
    storage = run.open_trajectories()
    if not user_labels_file(intent):  # a count the storage cannot give is refused before anything is written
        episodes_to_label(intent["episodes"], len(storage))
    run.save_config("intent")
    generator = torch.Generator().manual_seed(intent["seed"])
    pairwise = intent["feedback"] == "pairwise"
    # Pairwise feedback trains on the answered pairs [P, 2, T]; the other feedback types on scored episodes [K, T].
    data = label_pairs(config, storage, generator)[1] if pairwise else label_episodes(config, storage, generator)
    active = active_choice(data) if intent.get("active") is not None else None
    model = make_intent_model(config, load_vae(config))
    if model.featuriser_is_frozen:  # the VAE's encoder: its features of the labelled episodes, once, not per update
        data = model.cache_features(data).exclude(model.keys.observation)
    loss = make_intent_loss(config, model)
    holdout = HeldOut(**intent["holdout"]) if intent.get("holdout") is not None else None
    if holdout is not None and holdout.criterion == "ranking" and (pairwise or not hasattr(loss, "predicted_returns")):
        raise ConfigError(
            "intent.holdout.criterion=ranking ranks held-out scored episodes by the loss's predicted returns "
            "(RUDDERLoss.predicted_returns): it takes graded or binary feedback and such a loss."
        )
    held, best = None, {"loss": float("inf"), "update": 0, "model": None}
    labelled_data = data  # what the summary counts: every labelled example, held out or not
    if holdout is not None:  # its own generator: the split leaves the batches' draws as they were
        train_index, held_index = holdout.split(data.shape[0], torch.Generator().manual_seed(intent["seed"] + 1))
        data, held = data[train_index], data[held_index]
    delta = getattr(loss, "delta", None)  # RUDDER's look-ahead; a user's loss may have none
    longest = int(data["mask"].sum(-1).max())
    if delta is not None and delta >= longest:
        raise ConfigError(f"intent.loss.delta = {delta} must be below the longest training episode ({longest} steps).")
    optim = _optim_config(intent)
    optimizer = make_optimizer(model.parameters(), optim)
    logger = run.logger("intent")
    history, first_update = [], 0
    progress_path = run.checkpoint_path("intent_progress")
    if not intent["resume"]:
        progress_path.unlink(missing_ok=True)
    elif progress_path.exists():  # a previous run of this command was interrupted: continue it
        payload = run.load_checkpoint("intent_progress", with_config=True)
        if payload["config"]["intent"] != config["intent"]:
            raise ValueError(
                f"{progress_path} comes from a different intent config; use another run.dir or intent.resume=false."
            )
        state = payload["state"]
        load_state_dict_checked(model, state["model"], "intent")
        optimizer.load_state_dict(state["optimizer"])
        generator.set_state(state["generator"])
        history, first_update = state["history"], state["update"]
        best = state.get("holdout_best", best)
    every = intent["checkpoint_every"]
    batch_size = min(intent["batch_size"], data.shape[0])
    progress = tqdm(
        range(first_update, intent["updates"]),
        desc="train_intent",
        mininterval=2.0,
        initial=first_update,
        total=intent["updates"],
    )
    for update in progress:
        index = torch.randint(data.shape[0], (batch_size,), generator=generator)
        out = optimisation_step(loss, data[index], optimizer, optim)
        if update % 25 == 0 or update == intent["updates"] - 1:
            record = {"update": update, **{k: v.item() for k, v in out.items() if v.numel() == 1}}
            history.append(record)
            for key, value in record.items():
                if key != "update":
                    logger.log_scalar(key, value, step=update)
            progress.set_postfix(loss=round(record["loss"], 4), refresh=False)
        if held is not None and ((update + 1) % holdout.every == 0 or update == intent["updates"] - 1):
            held_loss = _held_out_measure(holdout, loss, held)
            logger.log_scalar(f"holdout_{holdout.criterion}", held_loss, step=update)
            if held_loss < best["loss"]:
                best = {"loss": held_loss, "update": update + 1, "model": _weights(model)}
        if (update + 1) % every == 0 and update + 1 < intent["updates"]:
            run.save_checkpoint(
                "intent_progress",
                {
                    "model": model.state_dict(),
                    "optimizer": optimizer.state_dict(),
                    "generator": generator.get_state(),
                    "history": history,
                    "update": update + 1,
                    **({"holdout_best": best} if held is not None else {}),
                },
            )
    if history:
        _plot_losses(history, run.path / "intent_loss.png")
    if best["model"] is not None:  # early stopping: the weights at the lowest held-out loss
        load_state_dict_checked(model, best["model"], "intent")
    final = history[-1] if history else {}
    labelled = (
        int(torch.unique(labelled_data["episode_id"][..., 0]).numel()) if pairwise else int(labelled_data.shape[0])
    )
    summary = {"intent_loss": final.get("loss", float("nan")), "labelled_episodes": labelled}
    if pairwise:
        summary.update(
            {
                "pairs": int(labelled_data.shape[0]),
                "pair_accuracy": final.get("pair_accuracy", float("nan")),
                "preference_mean": float(labelled_data["preference"][:, 0, 0].mean()),
            }
        )
    else:
        summary.update(
            {
                "final_prediction_mae": final.get("final_prediction_mae", float("nan")),
                "score_mean": float(labelled_data["score"][:, 0].mean()),
            }
        )
    if held is not None:
        summary.update(
            {
                "holdout_examples": int(held.shape[0]),
                "holdout_criterion": holdout.criterion,
                "holdout_best": best["loss"],  # the loss, or minus Spearman's rho
                "holdout_best_update": best["update"],
            }
        )
    published = {"model": _published_state(model), "labelled_episodes": labelled, "summary": summary}
    if active is not None:  # the episodes active selection chose: the calibration reads them, not a second choice
        published["active_choice"] = active
    if model.featuriser_is_frozen:  # which VAE's features it learned on: a retrained VAE must not slip in
        published["featuriser_sha256"] = _featuriser_digest(run)
    run.save_checkpoint("intent", published)
    progress_path.unlink(missing_ok=True)
    return summary
