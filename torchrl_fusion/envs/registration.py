"""What the pipeline needs to know about an environment, in one object per environment.

The recipes (``torchrl_fusion.pipeline``) never name an environment: they build everything from the
:class:`EnvRegistration` that the config's ``env.registration`` node instantiates (``_target_``: a function
of the user's options returning a registration). The three built-in environments are three such functions
(:mod:`torchrl_fusion.envs.registrations`); a user's environment is a function in the user's own package.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Callable, Mapping, Sequence

import torch
from tensordict import TensorDictBase, unravel_key
from tensordict.utils import NestedKey
from torch import nn
from torchrl.data import Categorical, OneHot
from torchrl.envs import EnvBase

__all__ = [
    "EnvRegistration",
    "IntentFeatures",
    "Metric",
    "default_metrics",
    "episode_return",
    "mean_signal_metric",
    "sum_signal_metric",
]


@dataclass(frozen=True)
class Metric:
    """One evaluation metric: a number per episode, averaged over episodes and then over seeds.

    Attributes:
        name: the column name (``"desired_visits"``).
        fn: ``episode → float``; the episode is a ``[T]`` tensordict of one complete episode (a collector's
            output: the per-step signals at ``("next", key)``).
        higher_is_better: the direction shown as ↑ / ↓ and used by the reproduction's criteria.
        main: whether the metric is one of the table's default columns.
        wishes: the wishes (``intent.mode`` values) whose tables show the metric; ``None``: every table.
            A metric of another wish is shown as ``--``, as the paper does.
        own: a metric this project adds (not one of the paper's columns); the paper's criteria do not mark it.
    """

    name: str
    fn: Callable[[TensorDictBase], float]
    higher_is_better: bool
    main: bool = True
    wishes: tuple[str, ...] | None = None
    own: bool = False


def sum_signal_metric(key: NestedKey) -> Callable[[TensorDictBase], float]:
    """``episode → Σ_t signal_t`` (e.g. the number of steps in a region)."""

    def metric(episode: TensorDictBase) -> float:
        return episode.get(unravel_key(("next", key))).float().sum().item()

    return metric


def mean_signal_metric(key: NestedKey, scale: float = 1.0) -> Callable[[TensorDictBase], float]:
    """``episode → scale · mean_t signal_t`` (e.g. the percentage of steps in a region with ``scale=100``)."""

    def metric(episode: TensorDictBase) -> float:
        return scale * episode.get(unravel_key(("next", key))).float().sum().item() / episode.shape[0]

    return metric


def episode_return(episode: TensorDictBase) -> float:
    """``episode → Σ_t r_t``, the undiscounted return of one episode (every registration's ``score`` metric)."""
    return episode.get(("next", "reward")).float().sum().item()


def default_metrics(signals: Sequence[str]) -> list[Metric]:
    """Step counts of the ``in_desired`` / ``in_undesired`` signals that are declared, and the return as ``score``."""
    metrics = []
    if "in_desired" in signals:
        metrics.append(Metric("desired_visits", sum_signal_metric("in_desired"), True, wishes=("preference", "mixed")))
    if "in_undesired" in signals:
        metrics.append(
            Metric("undesired_visits", sum_signal_metric("in_undesired"), False, wishes=("avoidance", "mixed"))
        )
    return metrics + [Metric("score", episode_return, True)]


def _default_wishes(signals: Sequence[str]) -> dict[str, dict[str, float]]:
    wishes = {}
    if "in_desired" in signals:
        wishes["preference"] = {"in_desired": 1.0}
    if "in_undesired" in signals:
        wishes["avoidance"] = {"in_undesired": -1.0}
    if "in_desired" in signals and "in_undesired" in signals:
        wishes["mixed"] = {"in_desired": 1.0, "in_undesired": -1.0}
    return wishes


@dataclass(frozen=True)
class IntentFeatures:
    """A state featuriser of the intent model: which observation it reads and what it makes of it.

    Attributes:
        observation_key: the tensordict entry the featuriser reads.
        module: maps ``[N, *obs_shape]`` (``[N, D]`` with ``extra_keys``) to ``[N, num_features]``; ``None``
            flattens the observation.
        num_features: its output size.
        extra_keys: further per-step entries of the state, flattened and concatenated after the (vector)
            observation before ``module`` (:attr:`~torchrl_fusion.modules.IntentKeys.extra_observations`).
    """

    observation_key: NestedKey
    module: nn.Module | None
    num_features: int
    extra_keys: tuple[NestedKey, ...] = ()


@dataclass
class EnvRegistration:
    """Everything the pipeline knows about one environment.

    The action count and the observation size are read from the env's specs (:meth:`probe`), never declared.

    Args:
        name (str): a short name, recorded in checkpoints and shown in tables.
        make_env (callable): ``(num_envs, seed) → EnvBase`` with batch size ``[num_envs]`` (or a ``SerialEnv`` /
            ``ParallelEnv`` of ``num_envs`` envs). A top-level function or a ``functools.partial`` of one, so that
            collector workers can pickle it. Its discrete action is categorical or one-hot; a boolean
            ``"action_mask"`` is used when present; the signals below are written at ``("next", key)`` every step.

    Keyword Args:
        observation_key (NestedKey): the observation the task network reads. Defaults to ``"observation"``, or,
            when the env has no such entry, its only observation (besides the signals and ``"action_mask"``):
            torchrl's ``GymWrapper`` names an image observation ``"pixels"``.
        signals (sequence of str): the per-step entries a user's wish may read (booleans or floats), e.g.
            ``("in_desired", "in_undesired")``. Stored with every step, so scores and metrics read stored data only.
        wishes (mapping, optional): named wishes, ``name → {signal: weight}`` (see
            :class:`~torchrl_fusion.feedback.SignalWish`); ``intent.mode`` picks one. Defaults to ``preference``
            (+1 per ``in_desired`` step), ``avoidance`` (−1 per ``in_undesired`` step) and ``mixed`` (both), for
            the signals that are declared.
        metrics (sequence of Metric, optional): the evaluation's metrics. Defaults to the step counts of
            ``in_desired`` / ``in_undesired`` and the return (``score``).
        q_network (callable, optional): ``(num_actions) → nn.Module`` on ``observation_key``, replacing the
            default MLP (``task.hidden``) on the flattened observation.
        intent_features (mapping, optional): named featurisers, ``name → (() → IntentFeatures)``, selectable with
            ``intent.features``; ``"observation"`` (the flattened observation) is always available.
        targets (mapping, optional): this project's target for dynamic fusion per wish, read by the reproduction
            (``{"adherence": {metric: {"gap": 0.9} | {"at_least": x}}, "score_ratio": 0.95 | "score_at_least": x}``).
        render (callable, optional): ``step tensordict → RGB frame``, for replays of stored episodes.

    Examples:
        >>> from torchrl_fusion.testing import LineWorldEnv
        >>> registration = EnvRegistration("line", lambda num_envs, seed: LineWorldEnv(batch_size=[num_envs]))
        >>> registration.num_actions, registration.observation_shape
        (3, torch.Size([8]))
    """

    name: str
    make_env: Callable[[int, int], EnvBase]
    observation_key: NestedKey = "observation"
    signals: Sequence[str] = ()
    wishes: Mapping[str, Mapping[str, float]] | None = None
    metrics: Sequence[Metric] | None = None
    q_network: Callable[[int], nn.Module] | None = None
    intent_features: Mapping[str, Callable[[], IntentFeatures]] = field(default_factory=dict)
    targets: Mapping[str, dict] = field(default_factory=dict)
    render: Callable[[TensorDictBase], torch.Tensor] | None = None

    def __post_init__(self) -> None:
        if not callable(self.make_env):
            raise TypeError(f"EnvRegistration {self.name!r}: make_env must be callable, got {self.make_env!r}.")
        self.signals = tuple(self.signals)
        if self.wishes is None:
            self.wishes = _default_wishes(self.signals)
        for wish, terms in self.wishes.items():
            unknown = sorted(set(terms) - set(self.signals))
            if unknown:
                raise ValueError(
                    f"EnvRegistration {self.name!r}: wish {wish!r} reads undeclared signals {unknown}; "
                    f"declared: {list(self.signals)}."
                )
        self.metrics = tuple(self.metrics) if self.metrics is not None else tuple(default_metrics(self.signals))
        names = [m.name for m in self.metrics]
        if len(set(names)) != len(names):
            raise ValueError(f"EnvRegistration {self.name!r}: duplicate metric names in {names}.")

    def _observation_candidates(self, env: EnvBase) -> list[NestedKey]:
        """The env's observation entries that a network could read: not a declared signal, not the action mask."""
        ignored = {*self.signals, "action_mask"}
        return [key for key in env.observation_spec.keys(True, True) if key not in ignored]

    @functools.cached_property
    def _specs(self) -> tuple[int, torch.Size, str, bool, torch.dtype]:
        env = self.make_env(1, 0)
        try:
            action = env.full_action_spec[env.action_keys[0]]
            if not isinstance(action, (Categorical, OneHot)):
                raise TypeError(
                    f"EnvRegistration {self.name!r}: the action spec must be discrete (Categorical or "
                    f"OneHot), got {type(action).__name__}."
                )
            num_actions = int(action.space.n)
            if self.observation_key == "observation" and "observation" not in env.observation_spec.keys():
                # The default name is not there (torchrl's GymWrapper calls an image observation "pixels"): take
                # the env's only observation when it has exactly one, and say so.
                candidates = self._observation_candidates(env)
                if len(candidates) == 1:
                    print(
                        f"[env] EnvRegistration {self.name!r}: no 'observation' entry; the networks read the env's "
                        f"only observation, {candidates[0]!r} (EnvRegistration(observation_key=...) chooses one)."
                    )
                    self.observation_key = candidates[0]
            observation = env.observation_spec[self.observation_key]
            shape = observation.shape[len(env.batch_size) :]
            encoding = "one_hot" if isinstance(action, OneHot) else "categorical"
            has_mask = "action_mask" in env.observation_spec.keys()
        except KeyError:
            raise KeyError(
                f"EnvRegistration {self.name!r}: the env has no observation {self.observation_key!r}; its "
                f"observations: {self._observation_candidates(env)} (name one with EnvRegistration(observation_key=...))."
            ) from None
        finally:
            env.close(raise_if_closed=False)  # a batched env that never started is "closed" already
        return num_actions, torch.Size(shape), encoding, has_mask, observation.dtype

    def probe(self) -> EnvRegistration:
        """Reads the env's specs once (one env of one sub-environment, never stepped) and returns the registration:
        the action count, the observation's shape and dtype, the action encoding, the mask, and — when the env has
        no ``"observation"`` entry — which observation the networks read."""
        _ = self._specs
        return self

    @property
    def num_actions(self) -> int:
        """The number of discrete actions, read from the env's action spec."""
        return self._specs[0]

    @property
    def observation_shape(self) -> torch.Size:
        """The shape of one observation (without batch dimensions), read from the env's observation spec."""
        return self._specs[1]

    @property
    def observation_dtype(self) -> torch.dtype:
        """The dtype of the observation the networks read (an integer image is cast by the default network)."""
        return self._specs[4]

    @property
    def action_space(self) -> str:
        """``"categorical"`` or ``"one_hot"``: the encoding of the env's action."""
        return self._specs[2]

    @property
    def action_mask_key(self) -> str | None:
        """``"action_mask"`` when the env writes a boolean mask of the legal actions, else ``None``."""
        return "action_mask" if self._specs[3] else None

    @property
    def metric_names(self) -> list[str]:
        return [m.name for m in self.metrics]

    def metric(self, name: str) -> Metric:
        for metric in self.metrics:
            if metric.name == name:
                return metric
        raise KeyError(f"{self.name!r} has no metric {name!r}; its metrics: {self.metric_names}.")

    def episode_metrics(self, episode: TensorDictBase) -> dict[str, float]:
        """Every metric of one complete episode ``[T]``."""
        return {metric.name: float(metric.fn(episode)) for metric in self.metrics}

    def features(self, name: str) -> IntentFeatures:
        """The intent featuriser ``name`` (``"observation"``: the flattened observation)."""
        if name in self.intent_features:
            return self.intent_features[name]()
        if name == "observation":
            size = int(self.observation_shape.numel())  # probes the specs first: they may settle the key
            return IntentFeatures(self.observation_key, None, size)
        raise ValueError(
            f"intent.features = {name!r} is not a featuriser of {self.name!r}; "
            f"choose from {['observation', *self.intent_features]}, or give a _target_."
        )
