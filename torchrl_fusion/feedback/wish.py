"""A user's wish: how an episode is scored from the per-step signals stored with it."""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Callable, Mapping, Protocol, Sequence, runtime_checkable

import torch
from tensordict import TensorDictBase, unravel_key
from tensordict.utils import NestedKey

from torchrl_fusion._checks import builds

__all__ = ["MODES", "Wish", "WishTerm", "SignalWish", "EpisodeScoreWish", "as_wish"]


@runtime_checkable
class Wish(Protocol):
    """What a wish is to the library: anything with ``episode_scores(episodes [B, T], mask_key) → scores [B]``
    (:class:`SignalWish`, :class:`EpisodeScoreWish`, or a user's class)."""

    def episode_scores(self, episodes: TensorDictBase, mask_key: NestedKey = "mask") -> torch.Tensor: ...


# The paper's three wishes over the ``in_desired`` / ``in_undesired`` signals.
MODES = {
    "preference": {"in_desired": 1.0},
    "avoidance": {"in_undesired": -1.0},
    "mixed": {"in_desired": 1.0, "in_undesired": -1.0},
}


def _valid(episodes: TensorDictBase, mask_key: NestedKey) -> torch.Tensor:
    mask = episodes.get(mask_key, None)
    if mask is None:
        return torch.ones(episodes.batch_size, dtype=torch.bool)
    return mask.reshape(episodes.batch_size)


@dataclass(frozen=True)
class WishTerm:
    """One term of a :class:`SignalWish`: ``weight · f(signal)`` per step.

    ``f`` is the signal itself (a boolean counts as 0/1), or, with ``above`` / ``below``, whether the signal
    lies above / below that threshold (``speed > 25``).
    """

    signal: str
    weight: float = 1.0
    above: float | None = None
    below: float | None = None

    def __post_init__(self):
        if not isinstance(self.signal, str) or not self.signal:
            raise ValueError(f"a wish term needs a signal name, got {self.signal!r}.")
        if self.above is not None and self.below is not None:
            raise ValueError(f"wish term on {self.signal!r}: give 'above' or 'below', not both.")
        if not torch.isfinite(torch.tensor(float(self.weight))):
            raise ValueError(f"wish term on {self.signal!r}: the weight must be finite, got {self.weight}.")

    def per_step(self, episodes: TensorDictBase) -> torch.Tensor:
        value = episodes.get(unravel_key(("next", self.signal)), None)
        if value is None:
            raise KeyError(
                f"the wish reads the per-step signal {unravel_key(('next', self.signal))!r}, which the episodes do not hold; "
                f"they hold {sorted(str(k) for k in episodes.get('next').keys())}."
            )
        value = value.reshape(episodes.batch_size).to(torch.float32)
        if self.above is not None:
            value = (value > self.above).to(torch.float32)
        elif self.below is not None:
            value = (value < self.below).to(torch.float32)
        return self.weight * value


class SignalWish:
    """A wish as a weighted sum of per-step signals: ``score = Σ_t Σ_k w_k · f_k(signal_k,t)`` over valid steps.

    Args:
        terms (mapping or sequence): ``{signal: weight}``, or a list of :class:`WishTerm` (or of dicts with
            ``signal``, ``weight`` and optionally ``above`` / ``below``).

    Examples:
        >>> from tensordict import TensorDict
        >>> steps = TensorDict({"next": {"speed": torch.tensor([[20.0, 30.0, 31.0]])}}, batch_size=[1, 3])
        >>> SignalWish([{"signal": "speed", "above": 25.0, "weight": -1.0}]).episode_scores(steps)
        tensor([-2.])
    """

    def __init__(self, terms: Mapping[str, float] | Sequence[WishTerm | Mapping]) -> None:
        if isinstance(terms, Mapping):
            terms = [WishTerm(signal, float(weight)) for signal, weight in terms.items()]
        else:
            terms = [term if isinstance(term, WishTerm) else WishTerm(**term) for term in terms]
        if not terms:
            raise ValueError("a SignalWish needs at least one term.")
        self.terms = tuple(terms)

    @property
    def signals(self) -> list[str]:
        return [term.signal for term in self.terms]

    @property
    def sign(self) -> float:
        """−1 when every term penalises (an avoidance wish: binary labels are −1/0), else +1."""
        return -1.0 if all(term.weight < 0 for term in self.terms) else 1.0

    def step_scores(self, episodes: TensorDictBase, mask_key: NestedKey = "mask") -> torch.Tensor:
        """The per-step contributions ``[B, T]`` (0 on padded steps)."""
        per_step = sum(term.per_step(episodes) for term in self.terms)
        return per_step * _valid(episodes, mask_key)

    def episode_scores(self, episodes: TensorDictBase, mask_key: NestedKey = "mask") -> torch.Tensor:
        """The scores ``[B]`` of padded episodes ``[B, T]``."""
        return self.step_scores(episodes, mask_key).sum(-1)

    def describe(self) -> str:
        """The wish in words, for a person scoring by it.

        Examples:
            >>> SignalWish({"in_desired": 1.0, "in_undesired": -1.0}).describe()
            '+1 for each step in_desired; −1 for each step in_undesired'
            >>> SignalWish([{"signal": "speed", "above": 25.0, "weight": -0.5}]).describe()
            '−0.5 for each step with speed above 25'
        """

        def term(t: WishTerm) -> str:
            weight = f"{'+' if t.weight >= 0 else '−'}{abs(t.weight):g}"
            if t.above is not None:
                return f"{weight} for each step with {t.signal} above {t.above:g}"
            if t.below is not None:
                return f"{weight} for each step with {t.signal} below {t.below:g}"
            return f"{weight} for each step {t.signal}"

        return "; ".join(term(t) for t in self.terms)

    def __repr__(self) -> str:
        return f"SignalWish({list(self.terms)})"


def _import(path: str):
    """The scoring function an import path names: a Python function annotated to return a tensor (a path read from a
    config is not trusted to name anything else — ``os.system`` would be called with the episodes)."""
    module, _, name = path.rpartition(".")
    try:
        function = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError, ValueError) as err:
        raise ValueError(f"cannot import the episode scoring function {path!r}: {err}") from None
    if not builds(function, (torch.Tensor,)):
        raise ValueError(
            f"the episode scoring function {path!r} must be a Python function annotated to return a tensor: "
            f"def {name}(episodes, valid) -> torch.Tensor."
        )
    return function


class EpisodeScoreWish:
    """A wish given as a function that scores whole episodes.

    Args:
        score_fn (callable or str): ``(episodes [B, T], valid [B, T] bool) → scores [B]``, or its import path.

    Keyword Args:
        sign (float, optional): the sign of a substantial behaviour, for binary labels under label flips. Defaults to 1.

    Examples:
        >>> from tensordict import TensorDict
        >>> steps = TensorDict({"next": {"reward": torch.ones(2, 4, 1)}}, batch_size=[2, 4])
        >>> EpisodeScoreWish(lambda ep, valid: (ep["next", "reward"].squeeze(-1) * valid).sum(-1)).episode_scores(steps)
        tensor([4., 4.])
    """

    def __init__(
        self, score_fn: Callable[[TensorDictBase, torch.Tensor], torch.Tensor] | str, *, sign: float = 1.0
    ) -> None:
        self.score_fn = _import(score_fn) if isinstance(score_fn, str) else score_fn
        if not callable(self.score_fn):
            raise TypeError(f"EpisodeScoreWish needs a callable, got {self.score_fn!r}.")
        self.sign = float(sign)
        self.signals: list[str] = []

    def episode_scores(self, episodes: TensorDictBase, mask_key: NestedKey = "mask") -> torch.Tensor:
        scores = torch.as_tensor(self.score_fn(episodes, _valid(episodes, mask_key)), dtype=torch.float32)
        if scores.shape != (episodes.shape[0],):
            raise ValueError(
                f"the episode scoring function {self.score_fn!r} returned shape {tuple(scores.shape)}; "
                f"expected one score per episode, ({episodes.shape[0]},)."
            )
        return scores

    def describe(self) -> str:
        """The wish in words: the scoring function's name and the first sentence of its docstring."""
        name = getattr(self.score_fn, "__qualname__", repr(self.score_fn))
        doc = " ".join((getattr(self.score_fn, "__doc__", None) or "").split())
        first = doc.split(". ")[0].rstrip(".")
        return f"the episode's score by {name}" + (f": {first}" if first else "")

    def __repr__(self) -> str:
        return f"EpisodeScoreWish({getattr(self.score_fn, '__qualname__', self.score_fn)!r})"


def as_wish(wish) -> SignalWish | EpisodeScoreWish:
    """A wish object from a name of :data:`MODES`, a ``{signal: weight}`` mapping, a term list or a wish."""
    if isinstance(wish, str):
        if wish not in MODES:
            raise ValueError(f"unknown wish {wish!r}; the named wishes are {list(MODES)} (or give {{signal: weight}}).")
        return SignalWish(MODES[wish])
    if isinstance(wish, (Mapping, list, tuple)):
        return SignalWish(wish)
    if hasattr(wish, "episode_scores"):
        return wish
    raise TypeError(f"a wish is a name, a {{signal: weight}} mapping, a term list or a wish object, got {wish!r}.")
