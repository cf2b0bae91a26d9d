"""Active selection for the simulated user (``intent.active``): the stored episodes it scores are chosen in rounds,
each round those a small ensemble of intent models, trained on the scores so far, disagrees on most."""

from __future__ import annotations

import torch
from tensordict import TensorDict, pad
from tqdm.auto import tqdm

from torchrl_fusion.data import TrajectoryStorage
from torchrl_fusion.feedback import ActiveSelection, most_uncertain, snippets
from torchrl_fusion.modules import VAE
from torchrl_fusion.objectives import OptimConfig, make_optimizer, optimisation_step
from torchrl_fusion.pipeline.config import ConfigError, episodes_to_label
from torchrl_fusion.pipeline.factories import make_intent_loss, make_intent_model
from torchrl_fusion.pipeline.wishes import keep_scores, make_simulated_human

__all__ = ["active_choice", "chosen_episodes", "label_actively", "rank_by_disagreement"]

_CHUNK = 256  # stored episodes read (and cut into snippets) at a time


def label_actively(config: dict, storage: TrajectoryStorage, generator: torch.Generator, vae: VAE | None = None):
    """The ``intent.episodes`` stored episodes (or Pong's snippets) the simulated user scores, chosen by
    :class:`~torchrl_fusion.feedback.ActiveSelection` (``intent.active``), with their ``"score"`` — what
    :func:`~torchrl_fusion.pipeline.intent.label_episodes` returns for a random choice.

    The candidates are every stored episode (one random snippet of each with ``intent.snippet_length``), in a random
    order whose head is the first round. Before each later round, ``ensemble`` intent models (``intent``'s
    architecture, loss and optimiser) train for ``updates`` updates on bootstrap resamples of the scored ones; the
    round asks for the unasked candidates their predicted returns spread most on (:func:`most_uncertain`). A skipped
    answer (the simulated user's ``skip_probability``) counts against the budget, as with random selection.
    """
    intent = config["intent"]
    selection = ActiveSelection(**intent["active"])
    budget = episodes_to_label(intent["episodes"], len(storage))
    human = make_simulated_human(config)
    pool = _candidates(storage, intent["snippet_length"], generator)
    scores = torch.zeros(pool.shape[0])
    asked = torch.zeros(pool.shape[0], dtype=torch.bool)
    answered = torch.zeros(pool.shape[0], dtype=torch.bool)
    per_round = selection.per_round(budget)
    for round_ in tqdm(range(selection.rounds), desc="active selection", mininterval=2.0):
        take = min(per_round, budget - int(asked.sum()))
        if take <= 0:
            break
        unasked = (~asked).nonzero().squeeze(-1)
        if round_ == 0 or not answered.any():  # nothing scored yet to disagree about: the random order's head
            chosen = unasked[:take]
        else:
            labelled = pool[answered]
            labelled.set("score", scores[answered].unsqueeze(-1).expand(labelled.shape).clone())
            predictions = _ensemble_predictions(config, selection, labelled, pool[unasked], generator, vae)
            chosen = unasked[most_uncertain(predictions, take)]
        score, ok = human.score(pool[chosen], generator)
        asked[chosen], answered[chosen[ok]], scores[chosen[ok]] = True, True, score[ok]
    return keep_scores(config, storage, pool, scores, answered)


def active_choice(episodes: TensorDict) -> dict:
    """What :func:`label_actively` chose, to keep with the intent model: the episode ids, the snippets' starts (or
    None) and the scores — :func:`chosen_episodes` rebuilds the same labelled episodes from it."""
    starts = episodes.get("snippet_start", None)
    return {
        "episode_id": episodes["episode_id"][:, 0].clone(),
        "snippet_start": None if starts is None else starts[:, 0].clone(),
        "score": episodes["score"][:, 0].clone(),
    }


def chosen_episodes(choice: dict, storage: TrajectoryStorage, snippet_length: int | None) -> TensorDict:
    """The labelled episodes :func:`active_choice` recorded, from the storage, with their scores: the calibration
    reads the episodes the intent model learned from without choosing them again."""
    episodes = storage.episodes(choice["episode_id"])
    if snippet_length:
        episodes = snippets(episodes, snippet_length, start=choice["snippet_start"])
    episodes.set("score", choice["score"].float().unsqueeze(-1).expand(episodes.shape).clone())
    return episodes


def rank_by_disagreement(
    config: dict,
    storage: TrajectoryStorage,
    scores: dict[int, float],
    candidates: list[int],
    generator: torch.Generator,
    selection: ActiveSelection | None = None,
    vae: VAE | None = None,
) -> list[int]:
    """The ``candidates`` (stored episode ids), most uncertain first: an ensemble (``selection``, default
    :class:`~torchrl_fusion.feedback.ActiveSelection`'s) trained on the episodes ``scores`` holds, as each round of
    :func:`label_actively` does — what the labelling app's ``label.order=active`` reorders its queue by."""
    if not scores or not candidates:
        return list(candidates)
    labelled = storage.episodes(list(scores))
    labelled.set("score", torch.tensor(list(scores.values())).unsqueeze(-1).expand(labelled.shape).clone())
    predictions = _ensemble_predictions(
        config, selection or ActiveSelection(), labelled, storage.episodes(candidates), generator, vae
    )
    return [candidates[i] for i in most_uncertain(predictions, len(candidates)).tolist()]


def _candidates(storage: TrajectoryStorage, snippet_length: int | None, generator: torch.Generator) -> TensorDict:
    """Every stored episode, padded to the longest (or one random snippet of each), in a random order."""
    ids = storage.episode_ids[torch.randperm(len(storage), generator=generator)]
    if not snippet_length:
        return storage.episodes(ids)
    # Long episodes are cut chunk by chunk: the padded episodes of the whole storage need not fit in memory at once.
    parts = [
        snippets(storage.episodes(ids[i : i + _CHUNK]), snippet_length, generator=generator)
        for i in range(0, ids.numel(), _CHUNK)
    ]
    horizon = max(part.shape[1] for part in parts)
    return torch.cat([pad(part, [0, 0, 0, horizon - part.shape[1]]) for part in parts])


def _ensemble_predictions(
    config: dict,
    selection: ActiveSelection,
    labelled: TensorDict,
    candidates: TensorDict,
    generator: torch.Generator,
    vae: VAE | None,
) -> torch.Tensor:
    """``[ensemble, K]``: each member's predicted return of the ``K`` candidates, after its training on a bootstrap
    resample of the ``labelled`` episodes."""
    intent = config["intent"]
    optim = OptimConfig(lr=intent["lr"], weight_decay=intent["weight_decay"], grad_clip=intent["grad_clip"])
    batch = min(intent["batch_size"], labelled.shape[0])
    predictions = []
    for _ in range(selection.ensemble):
        # Each member its own initialisation (the global RNG, seeded from the stage's generator) and resample.
        torch.manual_seed(int(torch.randint(2**31 - 1, (1,), generator=generator)))
        model = make_intent_model(config, vae)
        data = model.cache_features(labelled.copy()) if model.featuriser_is_frozen else labelled
        loss = make_intent_loss(config, model)
        if not callable(getattr(loss, "predicted_returns", None)):
            raise ConfigError(
                f"intent.active compares the ensemble's predicted returns: the loss {type(loss).__name__} has no "
                "predicted_returns(episodes) method (RUDDERLoss's and BradleyTerryLoss's have one)."
            )
        optimizer = make_optimizer(model.parameters(), optim)
        resample = torch.randint(labelled.shape[0], (labelled.shape[0],), generator=generator)
        for _ in range(selection.updates):
            optimisation_step(
                loss, data[resample[torch.randint(resample.numel(), (batch,), generator=generator)]], optimizer, optim
            )
        member = [loss.predicted_returns(candidates[i : i + _CHUNK]) for i in range(0, candidates.shape[0], _CHUNK)]
        predictions.append(torch.cat(member))
    return torch.stack(predictions)
