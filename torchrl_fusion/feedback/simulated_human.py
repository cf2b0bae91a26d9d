"""The simulated human of the paper's appendix A: trajectory scores from stored per-step signals."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.utils import NestedKey

from torchrl_fusion.feedback.wish import EpisodeScoreWish, SignalWish, as_wish

__all__ = ["FEEDBACK_TYPES", "FeedbackNoise", "SimulatedHuman", "snippets"]

FEEDBACK_TYPES = ("graded", "binary", "pairwise")


@dataclass(frozen=True)
class FeedbackNoise:
    """Imperfect feedback, for robustness studies (all off by default).

    Attributes:
        flip_probability: probability that a label is flipped — a binary label ``b`` becomes ``s − b``
            where ``s`` is the mode's sign (1 ↔ 0, or −1 ↔ 0 in avoidance); a graded score changes sign.
        score_std: standard deviation of Gaussian noise added to graded scores.
        skip_probability: probability that the human does not label a trajectory (its score is NaN and
            ``SimulatedHuman.score`` reports it in the returned ``labelled`` mask).
    """

    flip_probability: float = 0.0
    score_std: float = 0.0
    skip_probability: float = 0.0

    def __post_init__(self):
        for name in ("flip_probability", "skip_probability"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"{name} must lie in [0, 1], got {value}.")
        if self.score_std < 0:
            raise ValueError(f"score_std must be >= 0, got {self.score_std}.")

    @property
    def active(self) -> bool:
        return self.flip_probability > 0 or self.score_std > 0 or self.skip_probability > 0


class SimulatedHuman:
    """Scores whole trajectories from the per-step signals stored with them — never from a live env.

    What the human wants is a *wish* (:class:`SignalWish`, :class:`EpisodeScoreWish`, or a wish name): the
    graded score is the wish's score of the episode's valid steps. The named wishes of the paper read the
    ``in_desired`` / ``in_undesired`` signals: ``preference`` +1 per desired step, ``avoidance`` −1 per
    undesired step, ``mixed`` both. Highway's conflict experiment adds a term −1 per step above a speed limit
    (``SignalWish([..., {"signal": "speed", "above": 25.0, "weight": -1.0}])``).

    Pairwise feedback (:meth:`compare`) answers "which of these two episodes is closer to what you want": the one with
    the larger graded score, or "equal" (0.5) when the scores tie.

    Binary feedback keeps only whether the behaviour was substantial: ``sign(score)`` if
    ``|score| >= binary_fraction · length``, else 0 — for ``preference`` exactly the paper's "1 if the
    preferred states fill at least 25 % of the trajectory, 0 otherwise"; for a wish of negative terms only
    (``avoidance``) the label is −1/0, so that the intent model learns to stay away from the avoided states
    rather than to seek them.

    Args:
        wish (str, mapping, SignalWish or EpisodeScoreWish): a name of :data:`MODES`, a ``{signal: weight}``
            mapping, or a wish object.

    Keyword Args:
        feedback (str, optional): ``"graded"`` (default), ``"binary"`` or ``"pairwise"`` (answers :meth:`compare`).
        binary_fraction (float, optional): the binary threshold as a fraction of the length. Defaults to 0.25.
        noise (FeedbackNoise, optional): imperfect feedback; none by default.
        mask_key (NestedKey, optional): the validity mask of padded episodes. Defaults to ``"mask"``.

    Examples:
        >>> steps = TensorDict({"next": {"in_desired": torch.tensor([[[True], [True], [False], [False]]]),
        ...                             "in_undesired": torch.tensor([[[False], [False], [False], [True]]])}},
        ...                    batch_size=[1, 4])
        >>> SimulatedHuman("mixed").score(steps)[0]
        tensor([1.])
        >>> SimulatedHuman({"in_undesired": -2.0}, feedback="binary").score(steps)[0]
        tensor([-1.])
        >>> SimulatedHuman("preference", feedback="pairwise").compare(steps, steps[:, :1])[0]  # 2 desired steps vs 1
        tensor([1.])
    """

    def __init__(
        self,
        wish: str | Mapping[str, float] | SignalWish | EpisodeScoreWish,
        *,
        feedback: str = "graded",
        binary_fraction: float = 0.25,
        noise: FeedbackNoise | None = None,
        mask_key: NestedKey = "mask",
    ) -> None:
        if feedback not in FEEDBACK_TYPES:
            raise ValueError(f"unknown feedback type {feedback!r}; choose one of {FEEDBACK_TYPES}.")
        if not 0.0 < binary_fraction <= 1.0:
            raise ValueError(f"binary_fraction must lie in (0, 1], got {binary_fraction}.")
        self.wish = as_wish(wish)
        self.feedback = feedback
        self.binary_fraction = binary_fraction
        self.noise = noise if noise is not None else FeedbackNoise()
        self.mask_key = mask_key

    def _lengths(self, episodes: TensorDictBase) -> torch.Tensor:
        mask = episodes.get(self.mask_key, None)
        if mask is None:
            return torch.full((episodes.shape[0],), episodes.shape[1])
        return mask.reshape(episodes.batch_size).sum(-1)

    def score(
        self, episodes: TensorDictBase, generator: torch.Generator | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Scores ``[B]`` of padded episodes ``[B, T]`` and the mask ``[B]`` of labelled ones.

        Args:
            episodes (TensorDictBase): with the signals at ``("next", key)`` and, if padded, the mask.
            generator (torch.Generator, optional): randomness of the noise models.
        """
        if self.feedback == "pairwise":
            raise ValueError("pairwise feedback compares two episodes: call compare(first, second), not score().")
        return self._scores(episodes, generator)

    def _graded(self, episodes: TensorDictBase) -> torch.Tensor:
        if episodes.ndim != 2:
            raise ValueError(f"expected [B, T] episodes, got batch size {tuple(episodes.batch_size)}.")
        score = self.wish.episode_scores(episodes, self.mask_key)
        if not torch.isfinite(score).all():
            row = int((~torch.isfinite(score)).nonzero()[0])
            raise ValueError(
                f"the wish {self.wish!r} scored episode row {row} as {score[row].item()}; scores must be finite."
            )
        return score

    def compare(
        self, first: TensorDictBase, second: TensorDictBase, generator: torch.Generator | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Answers ``[B]`` pairs of padded episodes ``[B, T]`` (the two may be padded to other lengths): the
        probability that the first is preferred — 1, 0, or 0.5 when their graded scores tie — and the mask ``[B]`` of
        answered pairs.

        Noise (:class:`FeedbackNoise`): ``score_std`` perturbs each episode's graded score before the comparison,
        ``flip_probability`` turns an answer ``y`` into ``1 − y``, ``skip_probability`` leaves a pair unanswered
        (NaN).
        """
        if first.shape[0] != second.shape[0]:
            raise ValueError(f"compare takes pairs: {first.shape[0]} first episodes but {second.shape[0]} second ones.")
        a, b = self._graded(first), self._graded(second)
        n = a.shape[0]
        noise = self.noise
        if noise.score_std > 0:
            a = a + noise.score_std * torch.randn(n, generator=generator)
            b = b + noise.score_std * torch.randn(n, generator=generator)
        answer = (a > b).float() + 0.5 * (a == b).float()
        if noise.flip_probability > 0:
            answer = torch.where(torch.rand(n, generator=generator) < noise.flip_probability, 1.0 - answer, answer)
        answered = torch.ones(n, dtype=torch.bool)
        if noise.skip_probability > 0:
            answered = torch.rand(n, generator=generator) >= noise.skip_probability
        return torch.where(answered, answer, float("nan")), answered

    def _scores(self, episodes: TensorDictBase, generator: torch.Generator | None) -> tuple[torch.Tensor, torch.Tensor]:
        score = self._graded(episodes)
        if self.feedback == "binary":
            score = torch.where(score.abs() >= self.binary_fraction * self._lengths(episodes), torch.sign(score), 0.0)
        labelled = torch.ones_like(score, dtype=torch.bool)
        if self.noise.active:
            score, labelled = self._add_noise(score, generator)
        return score, labelled

    def _add_noise(self, score: torch.Tensor, generator: torch.Generator | None) -> tuple[torch.Tensor, torch.Tensor]:
        noise = self.noise
        n = score.shape[0]
        if noise.score_std > 0 and self.feedback == "graded":
            score = score + noise.score_std * torch.randn(n, generator=generator)
        if noise.flip_probability > 0:
            flip = torch.rand(n, generator=generator) < noise.flip_probability
            if self.feedback == "binary":
                score = torch.where(flip, self.wish.sign - score, score)
            else:
                score = torch.where(flip, -score, score)
        labelled = torch.rand(n, generator=generator) >= noise.skip_probability
        return torch.where(labelled, score, float("nan")), labelled


def snippets(
    episodes: TensorDictBase,
    length: int = 50,
    *,
    mask_key: NestedKey = "mask",
    generator: torch.Generator | None = None,
    start: torch.Tensor | None = None,
) -> TensorDict:
    """One random window of ``length`` steps from each padded episode (Pong's 50-step snippets).

    Episodes shorter than ``length`` are kept whole (padded). The windows come back as a
    ``[B, length]`` TensorDict with their own ``mask``, ready to be scored on their own steps by
    :meth:`SimulatedHuman.score`; ``"snippet_start"`` records where each one starts. ``start`` (``[B]``) cuts the
    windows at given steps instead (the same snippets again, from their recorded starts).
    """
    if length < 1:
        raise ValueError(f"snippet length must be >= 1, got {length}.")
    batch, horizon = episodes.shape
    mask = episodes.get(mask_key, None)
    lengths = mask.reshape(batch, horizon).sum(-1) if mask is not None else torch.full((batch,), horizon)
    latest_start = (lengths - length).clamp_min(0)
    if start is None:
        start = (torch.rand(batch, generator=generator) * (latest_start + 1)).floor().long().clamp_max(latest_start)
    else:
        start = torch.as_tensor(start, dtype=torch.long).reshape(batch).clamp(min=0).minimum(latest_start)
    offsets = torch.arange(length)
    index = start.unsqueeze(-1) + offsets  # [B, length]
    valid = index < lengths.unsqueeze(-1)
    index = index.clamp_max(horizon - 1)
    rows = torch.arange(batch).unsqueeze(-1).expand(batch, length)
    windows = episodes[rows, index]
    windows.set(mask_key, valid)
    windows.set("snippet_start", start.unsqueeze(-1).expand(batch, length).clone())
    return windows
