"""The user's wish as a config states it: the wish itself, its name, the target dynamic fusion is judged against, and
the simulated user who scores episodes by it."""

from __future__ import annotations

from torchrl_fusion.feedback import FeedbackNoise, SimulatedHuman, Wish, as_wish
from torchrl_fusion.pipeline.config import ConfigError
from torchrl_fusion.pipeline.factories import build, registration

__all__ = [
    "DEFAULT_TARGETS",
    "WISH_DESCRIPTION_KEYS",
    "make_simulated_human",
    "make_wish",
    "measures_wish_score",
    "wish_name",
    "wish_targets",
]


# Keys of an ``intent.wish`` node that describe the wish rather than build it: they are never signals or arguments.
WISH_DESCRIPTION_KEYS = ("name", "targets")


def _wish_node(config: dict):
    """``intent.wish`` without its description keys (``name``, ``targets``), or None."""
    wish = config["intent"].get("wish")
    if isinstance(wish, dict):
        wish = {k: v for k, v in wish.items() if k not in WISH_DESCRIPTION_KEYS}
    return wish


def make_wish(config: dict):
    """The user's wish of ``intent``: ``intent.wish`` (a ``{signal: weight}`` mapping, ``{terms: [...]}`` or a
    ``_target_``; its ``name`` and ``targets`` keys describe it, see :func:`wish_name`), else the registration's wish
    named by ``intent.mode``. Refuses a wish reading a signal the registration does not declare."""
    intent = config["intent"]
    reg = registration(config)
    wish = _wish_node(config)
    if wish is None:
        if intent["mode"] not in reg.wishes:
            raise ConfigError(
                f"intent.mode = {intent['mode']!r} is not a wish of {reg.name!r} (its wishes: "
                f"{sorted(reg.wishes)}); name one, or give intent.wish."
            )
        wish = dict(reg.wishes[intent["mode"]])
    elif isinstance(wish, dict) and "_target_" in wish:
        wish = build(wish, "intent.wish", kinds=(Wish,))
    elif isinstance(wish, dict) and set(wish) == {"terms"}:
        wish = wish["terms"]
    try:
        wish = as_wish(wish)
    except (TypeError, ValueError) as err:
        raise ConfigError(f"intent.wish: {err}") from None
    undeclared = sorted(set(getattr(wish, "signals", ())) - set(reg.signals))
    if undeclared:
        raise ConfigError(
            f"intent.wish reads signals {undeclared} that {reg.name!r} does not declare "
            f"(its signals: {list(reg.signals)})."
        )
    return wish


def wish_name(config: dict) -> str:
    """The wish's name, by which its metrics (:attr:`~torchrl_fusion.envs.Metric.wishes`) and the registration's
    ``targets`` are looked up: ``intent.wish.name`` when given, else ``intent.mode`` (a wish the registration names,
    or the mode an unnamed ``intent.wish`` is judged under)."""
    wish = config["intent"].get("wish")
    name = wish.get("name") if isinstance(wish, dict) else None
    return str(name) if name else config["intent"]["mode"]


# What dynamic fusion is judged against when neither the wish nor the registration states a target: the wish's own
# score of the evaluated episodes (the simulated user's noise-free graded score), and the task kept.
DEFAULT_TARGETS = {"adherence": {"wish_score": {"gap": 0.9}}, "score_ratio": 0.95}


def wish_targets(config: dict, default: bool = True) -> dict | None:
    """This project's target for dynamic fusion on ``config``'s wish: ``intent.wish.targets``, else the
    registration's ``targets[wish_name]``. With ``default`` (the verdict every evaluation prints) a wish without a
    stated target, or a target without an ``adherence`` part, is judged by :data:`DEFAULT_TARGETS` (the wish's own
    score); without it (the reproduction's tables) such a wish has no target: ``None``."""
    wish = config["intent"].get("wish")
    target = wish.get("targets") if isinstance(wish, dict) else None
    if target is None:
        target = registration(config).targets.get(wish_name(config))
    if not default:
        return None if target is None else dict(target)
    target = dict(target or {})
    if not target.get("adherence"):
        target["adherence"] = dict(DEFAULT_TARGETS["adherence"])
    if "score_ratio" not in target and "score_at_least" not in target:
        target["score_ratio"] = DEFAULT_TARGETS["score_ratio"]
    return target


def measures_wish_score(config: dict) -> bool:
    """Whether an evaluation of ``config`` records ``wish_score`` (the wish's own score of each episode): when the
    verdict judges adherence by it, i.e. no stated target names an adherence metric for the wish."""
    return "wish_score" in wish_targets(config)["adherence"]


def make_simulated_human(config: dict) -> SimulatedHuman:
    """The simulated user of ``intent``: its wish (:func:`make_wish`), feedback and noise (``intent.noise``)."""
    noise = config["intent"].get("noise")
    return SimulatedHuman(
        make_wish(config),
        feedback=config["intent"]["feedback"],
        noise=FeedbackNoise(**noise) if noise else None,
    )


def keep_scores(config: dict, storage, episodes, score, labelled):
    """The simulated user's answered episodes with their ``"score"`` at every step, the skipped ones left out; whole
    episodes' scores are also kept on the storage (under ``<mode>_<feedback>``), snippets' are not."""
    intent = config["intent"]
    if not intent["snippet_length"]:
        ids = episodes["episode_id"][:, 0]
        storage.set_scores(ids[labelled], score[labelled], name=f"{intent['mode']}_{intent['feedback']}")
    episodes = episodes[labelled]
    episodes.set("score", score[labelled].unsqueeze(-1).expand(episodes.shape).clone())
    return episodes
