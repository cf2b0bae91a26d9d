"""The whole pipeline's schema (:class:`PipelineConfig`, registered in hydra's ``ConfigStore`` as ``pipeline_schema``)
with the ``backend``, ``evaluate`` and ``label`` sections."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import List, Optional

from hydra.core.config_store import ConfigStore

from torchrl_fusion.pipeline.config.checks import ConfigError, _finite, _non_negative, _positive, _seed
from torchrl_fusion.pipeline.config.fusion import FusionConfig
from torchrl_fusion.pipeline.config.stages import (
    METHODS,
    EnvConfig,
    IntentConfig,
    MorlConfig,
    RunConfig,
    TaskConfig,
    VAEConfig,
)

__all__ = ["ALL_INTERFACES", "BACKENDS", "BackendConfig", "EvaluateConfig", "LabelConfig", "PipelineConfig"]


BACKENDS = ("local", "ray")


@dataclass
class BackendConfig:
    """Where the units of work of ``evaluate`` and ``recipes/reproduce.py`` run (:mod:`torchrl_fusion.backends`).

    ``local``: this process, one unit after another. ``ray``: Ray tasks on a local Ray instance (``address: null``) or
    on a running cluster (``address: auto`` or ``host:port``); ``pip install 'torchrl_fusion[ray]'``.
    """

    name: str = "local"  # local | ray
    address: Optional[str] = None  # ray: a cluster's address; null starts a local Ray instance
    num_cpus: Optional[int] = None  # ray, local instance: CPUs it may use (null: all of the machine's)
    max_retries: int = 3  # ray: times a unit whose worker died is run again
    threads: Optional[int] = None  # ray: torch threads per unit (null: the driver's, as a local run uses)

    def __post_init__(self):
        if self.name not in BACKENDS:
            raise ConfigError(f"backend.name = {self.name!r} is not a backend; choose from {list(BACKENDS)}.")
        _non_negative("backend", max_retries=self.max_retries)
        if self.num_cpus is not None:
            _positive("backend", num_cpus=self.num_cpus)
        if self.threads is not None:
            _positive("backend", threads=self.threads)


@dataclass
class EvaluateConfig:
    """Evaluation: every method over ``seeds`` × ``episodes`` greedy episodes."""

    methods: List[str] = field(default_factory=lambda: ["dqn", "rudder", "morl", "static", "dynamic"])
    columns: Optional[List[str]] = None  # the table's metrics; null: the registration's main metrics
    seeds: int = 10
    episodes: int = 300
    num_envs: int = 8
    seed: int = 100
    replays: bool = (
        False  # evaluation/replays/<method>_seed<seed>.gif: each seed's first episode, drawn by the env's render
    )

    def __post_init__(self):
        _seed("evaluate", seed=self.seed)
        unknown = [m for m in self.methods if m not in METHODS]
        if unknown or not self.methods:
            raise ConfigError(f"evaluate.methods names unknown methods {unknown}; choose from {list(METHODS)}.")
        _positive("evaluate", seeds=self.seeds, episodes=self.episodes, num_envs=self.num_envs)


ALL_INTERFACES = ("0.0.0.0", "::", "")
"""``label.host`` values that bind every network interface."""


LABEL_ORDERS = ("draw", "active")
"""The orders the labelling queue can be in (``label.order``)."""


@dataclass
class LabelConfig:
    """The labelling app (``recipes/label.py``): a person scores stored episodes in a browser."""

    host: str = "127.0.0.1"
    port: int = 8000
    # The Host names the app answers to (DNS-rebinding defence); null: 127.0.0.1 and localhost for a loopback host, the
    # host itself otherwise. Required when host serves every interface (0.0.0.0): the names annotators will type.
    allowed_hosts: Optional[List[str]] = None
    # The queue's length; null: intent.episodes (the intent stage's draw, in its order). Pairwise: the episodes the
    # intent.pairs comparisons are drawn among.
    episodes: Optional[int] = None
    score_min: float = 0.0  # the graded slider's range (binary feedback scores 0 = bad, 1 = good)
    score_max: float = 1.0
    max_frames: int = 300  # longer episodes are shown every k-th step
    # draw: the intent stage's draw order; active: after every refit_every new scores, the unscored episodes an
    # ensemble of intent models (trained on the scores so far) disagrees on most come first.
    order: str = "draw"
    refit_every: int = 10

    def __post_init__(self):
        _finite("label", score_min=self.score_min, score_max=self.score_max)
        if not self.score_min < self.score_max:
            raise ConfigError(f"label.score_min = {self.score_min} must be below label.score_max = {self.score_max}.")
        if not 0 <= self.port <= 65535:
            raise ConfigError(f"label.port must lie in [0, 65535], got {self.port}.")
        if self.allowed_hosts is None and self.host in ALL_INTERFACES:
            raise ConfigError(
                f"label.host={self.host} serves every interface: list the names annotators will open it by in "
                f"label.allowed_hosts (e.g. [my-machine.local, 192.168.1.20]); requests for any other Host are refused."
            )
        for name in self.allowed_hosts or ():
            if not isinstance(name, str) or not name or any(c in name for c in "/:@ "):
                raise ConfigError(f"label.allowed_hosts holds {name!r}; give host names without scheme or port.")
        _positive("label", max_frames=self.max_frames, refit_every=self.refit_every)
        if self.order not in LABEL_ORDERS:
            raise ConfigError(f"label.order must be one of {LABEL_ORDERS}, got {self.order!r}.")
        if self.episodes is not None:
            _positive("label", episodes=self.episodes)


@dataclass
class PipelineConfig:
    """Every stage's settings (one section each)."""

    run: RunConfig = field(default_factory=RunConfig)
    env: EnvConfig = field(default_factory=EnvConfig)
    task: TaskConfig = field(default_factory=TaskConfig)
    vae: VAEConfig = field(default_factory=VAEConfig)
    intent: IntentConfig = field(default_factory=IntentConfig)
    morl: MorlConfig = field(default_factory=MorlConfig)
    fusion: FusionConfig = field(default_factory=FusionConfig)
    evaluate: EvaluateConfig = field(default_factory=EvaluateConfig)
    label: LabelConfig = field(default_factory=LabelConfig)
    backend: BackendConfig = field(default_factory=BackendConfig)

    def __post_init__(self):
        # The schedule's range matters only where it is used: dynamic fusion (static fusion has its own T_ψ).
        fusion = self.fusion
        both = fusion.t_min is not None and fusion.t_max is not None
        if "dynamic" in self.evaluate.methods and both and fusion.t_min > fusion.t_max:
            raise ConfigError(
                f"fusion.t_min = {fusion.t_min} must not exceed fusion.t_max = {fusion.t_max} "
                f"(dynamic fusion's T_ψ range)."
            )


ConfigStore.instance().store(name="pipeline_schema", node=PipelineConfig)
