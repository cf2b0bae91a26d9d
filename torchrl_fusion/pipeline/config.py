"""The recipes' configuration: hydra structured configs, one typed schema per stage, every default here.

The schema (:class:`PipelineConfig`) is registered in hydra's ``ConfigStore`` as ``pipeline_schema``; the YAML
files shipped in :mod:`torchrl_fusion.configs` start from it (``defaults: [pipeline_schema, env: grid, _self_]``),
so a key that the schema does not have — in a YAML file or on the command line — is an error naming the key
and the file, a value of the wrong type is an error naming the setting, and :meth:`__post_init__` checks ranges.

The stages take the validated config as a plain ``dict`` (``OmegaConf.to_container``): picklable for collector
workers, storable in checkpoints, comparable across runs. Plug-ins are ``_target_`` nodes instantiated with
:func:`hydra.utils.instantiate`: the environment's registration (``env.registration``), the task network
(``task.network``), the intent featuriser (``intent.features``), the loss module (``intent.loss``), the reward
shaping (``task.shaping``), the user's wish (``intent.wish``) and the fusion operator (``fusion.operator``).

Examples:
    >>> config = load_config("quickstart", ["fusion.t_max=2", "run.dir=runs/example"])
    >>> config["fusion"]["t_max"], config["env"]["registration"]["_target_"]
    (2.0, 'torchrl_fusion.envs.registrations.grid')
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, List, Optional, Sequence

import yaml
from hydra import compose, initialize_config_dir
from hydra.core.config_store import ConfigStore
from hydra.core.global_hydra import GlobalHydra
from hydra.errors import HydraException
from omegaconf import MISSING, OmegaConf
from omegaconf.errors import ConfigKeyError, OmegaConfBaseException

from torchrl_fusion.calibration import ADHERENCE_ESTIMATORS, DEFAULT_RULES
from torchrl_fusion.pipeline.config_messages import key_error_in, nearest_keys, one_line, unknown_key

__all__ = [
    "CONFIG_DIR",
    "CONFIG_SEARCH_PATH",
    "ConfigError",
    "FUSION_SETTINGS",
    "PAPER_FUSION",
    "PipelineConfig",
    "apply_overrides",
    "composition_error",
    "DEFAULT_PAIRS",
    "episodes_to_label",
    "load_config",
    "save_config",
    "validate",
]

CONFIG_DIR = Path(__file__).resolve().parents[1] / "configs"
CONFIG_SEARCH_PATH = "pkg://torchrl_fusion.configs"
METHODS = ("dqn", "rudder", "morl", "static", "dynamic", "product", "mixture", "entropy_threshold", "entropy_weighted")
LOGGERS = ("csv", "tensorboard", "wandb")
DEFAULT_PAIRS = 300  # intent.pairs when null: comparisons a person can answer in a sitting
BACKENDS = ("local", "ray")


class ConfigError(ValueError):
    """A config that cannot run: an unknown key, a value of the wrong type or out of range. One line, no traceback."""


def _positive(section: str, **values) -> None:
    for name, value in values.items():
        if value is None or not value > 0:
            raise ConfigError(f"{section}.{name} must be > 0, got {value}.")


def _non_negative(section: str, **values) -> None:
    for name, value in values.items():
        if value is None or value < 0:
            raise ConfigError(f"{section}.{name} must be >= 0, got {value}.")


# Seeds feed torch, numpy (< 2**32) and per-iteration offsets (seed + iteration, seed + 1000): room is kept for those.
MAX_SEED = 2**31 - 1


def _seed(section: str, **values) -> None:
    for name, value in values.items():
        if not 0 <= value <= MAX_SEED:
            raise ConfigError(f"{section}.{name} must lie in [0, {MAX_SEED}], got {value}.")


def _finite(section: str, **values) -> None:
    for name, value in values.items():
        if value is not None and not math.isfinite(value):
            raise ConfigError(f"{section}.{name} must be finite, got {value}.")


@dataclass
class RunConfig:
    """Where a run lives: ``dir`` (every stage reads and writes it), the logger, and inherited run dirs."""

    dir: str = "runs/default"
    logger: str = "csv"  # csv | tensorboard | wandb (torchrl.record.loggers; the latter two when installed)
    inherit: List[str] = field(default_factory=list)  # run dirs whose checkpoints / trajectories this run reads
    # torch threads of every stage (torch.set_num_threads); null: torch's default, one per core. On a machine other
    # jobs share, 1 degrades gracefully (README, "Sizing a run"); results depend on it, so a run states it.
    threads: Optional[int] = None

    def __post_init__(self):
        if self.threads is not None:
            _positive("run", threads=self.threads)
        if self.logger not in LOGGERS:
            raise ConfigError(f"run.logger must be one of {LOGGERS}, got {self.logger!r}.")
        if not self.dir:
            raise ConfigError("run.dir must name a directory.")


@dataclass
class EnvConfig:
    """``registration``: a ``_target_`` returning an :class:`~torchrl_fusion.envs.EnvRegistration` (other keys: its options)."""

    registration: Any = MISSING
    num_envs: int = 8
    num_workers: int = 1  # > 1: a MultiSyncCollector with this many worker processes

    def __post_init__(self):
        if self.registration != MISSING and (
            not isinstance(self.registration, dict) or "_target_" not in self.registration
        ):
            raise ConfigError(
                f"env.registration must be a node with a _target_ (a function returning an "
                f"EnvRegistration), got {self.registration!r}."
            )
        _positive("env", num_envs=self.num_envs, num_workers=self.num_workers)


EPISODE_FORMATS = ("replay_buffer", "minari")


@dataclass
class EpisodeSource:
    """Where an imported policy's episodes are (``task.episodes``; :mod:`torchrl_fusion.interop`)."""

    format: str = ""  # "replay_buffer": a torchrl ReplayBuffer.dumps directory; "minari": a local Minari dataset
    path: Optional[str] = None  # the dumps directory, or the Minari datasets directory (default: Minari's own)
    dataset_id: Optional[str] = None  # the Minari dataset's id ("namespace/name-v0")

    def __post_init__(self):
        if self.format not in EPISODE_FORMATS:
            raise ConfigError(f"task.episodes.format must be one of {list(EPISODE_FORMATS)}, got {self.format!r}.")
        if self.format == "replay_buffer" and not self.path:
            raise ConfigError("task.episodes.format=replay_buffer needs task.episodes.path (the dumps directory).")
        if self.format == "minari" and not self.dataset_id:
            raise ConfigError("task.episodes.format=minari needs task.episodes.dataset_id.")


@dataclass
class TaskConfig:
    """The task DQN (torchrl ``DQNLoss``, double DQN, hard target updates, ε-greedy)."""

    seed: int = 0
    resume: bool = True  # started again in the same run.dir, continue from the latest checkpoint
    total_frames: int = 40000
    frames_per_batch: int = 160  # collector polling granularity
    episodes_per_batch: int = 8  # complete episodes per iteration, written to the trajectory storage
    gamma: float = 0.95
    lr: float = 0.001
    batch_size: int = 128
    updates_per_frame: float = 0.25
    learning_starts: int = 1000
    buffer_size: int = 100000
    target_update_interval: int = 200
    eps_init: float = 1.0
    eps_end: float = 0.1  # the paper's minimum ε
    eps_anneal_frames: int = 20000
    grad_clip: Optional[float] = 10.0
    # A RewardShaping node ({_target_: torchrl_fusion.transforms.RewardShaping, term: ..., scale: ...}): added to the
    # DQN's sampled rewards only (stored trajectories and scores keep the env reward).
    shaping: Any = None
    hidden: List[int] = field(default_factory=lambda: [256, 512, 512])  # the default MLP's layers
    network: Any = None  # a _target_ called with num_actions= and observation_shape=, instead of the default network
    eval_every: int = 25
    eval_episodes: int = 16
    storage_steps: int = 1000000
    # A policy trained elsewhere, personalised instead of training a DQN (README, "Bring your own policy"): a state
    # dict file (torch.save, read with weights_only) of a QValueActor or of its network (task.network / task.hidden
    # build the same architecture), or a TensorDict.from_module(actor).memmap directory; task.episodes are its episodes.
    policy: Optional[str] = None
    policy_sha256: Optional[str] = None  # pins task.policy: a file with another SHA-256 is refused
    # {format: replay_buffer, path: ...} or {format: minari, dataset_id: ..., path: ...} (EpisodeSource); a plain
    # node (hydra cannot assign a mapping to a structured node that is null), checked in __post_init__.
    episodes: Any = None

    def __post_init__(self):
        _seed("task", seed=self.seed)
        if (self.policy is None) != (self.episodes is None):
            raise ConfigError(
                "task.policy and task.episodes go together: an imported policy is personalised from its own episodes "
                "(the ones the user scores); give both, or neither to train the task DQN."
            )
        if self.policy_sha256 is not None and self.policy is None:
            raise ConfigError("task.policy_sha256 pins task.policy, which is not set.")
        if self.episodes is not None:
            if not isinstance(self.episodes, dict):
                raise ConfigError(f"task.episodes must be a mapping (EpisodeSource), got {self.episodes!r}.")
            unknown = sorted(set(self.episodes) - {"format", "path", "dataset_id"})
            if unknown:
                raise ConfigError(f"task.episodes has no {unknown}; its keys: format, path, dataset_id.")
            EpisodeSource(**self.episodes)
        _positive(
            "task",
            total_frames=self.total_frames,
            frames_per_batch=self.frames_per_batch,
            episodes_per_batch=self.episodes_per_batch,
            lr=self.lr,
            batch_size=self.batch_size,
            updates_per_frame=self.updates_per_frame,
            buffer_size=self.buffer_size,
            target_update_interval=self.target_update_interval,
            eps_anneal_frames=self.eps_anneal_frames,
            eval_every=self.eval_every,
            eval_episodes=self.eval_episodes,
            storage_steps=self.storage_steps,
        )
        _non_negative("task", learning_starts=self.learning_starts)
        if self.storage_steps < self.total_frames:
            raise ConfigError(
                f"task.storage_steps = {self.storage_steps} cannot hold the task stage's {self.total_frames} frames "
                f"(task.total_frames; every collected step is stored): raise it, with room for one more batch."
            )
        if not 0.0 <= self.gamma <= 1.0:
            raise ConfigError(f"task.gamma must lie in [0, 1], got {self.gamma}.")
        for name in ("eps_init", "eps_end"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ConfigError(f"task.{name} must lie in [0, 1], got {getattr(self, name)}.")
        if self.grad_clip is not None:
            _positive("task", grad_clip=self.grad_clip)
        if any(h < 1 for h in self.hidden):
            raise ConfigError(f"task.hidden must list positive layer sizes, got {self.hidden}.")


@dataclass
class VAEConfig:
    """The VAE for pixel observations (``intent.features=vae``)."""

    updates: int = 2000
    batch_size: int = 128
    lr: float = 0.001
    weight_decay: float = 0.000001
    grad_clip: Optional[float] = 10.0

    def __post_init__(self):
        _positive("vae", updates=self.updates, batch_size=self.batch_size, lr=self.lr)
        _non_negative("vae", weight_decay=self.weight_decay)


@dataclass
class IntentConfig:
    """The intent model: RUDDER on stored episodes scored by the simulated human (or by a user's score file)."""

    seed: int = 0
    # How many stored episodes are scored: a count, "all" of them, or a fraction in (0, 1] of them (resolved by
    # episodes_to_label when the storage is known: its size depends on how fast the task DQN learned).
    episodes: Any = 2000
    mode: str = "preference"  # a wish the env registration names (the paper's: preference | avoidance | mixed)
    wish: Any = None  # instead of the mode's: {signal: weight}, a term list, or a _target_ (e.g. an EpisodeScoreWish)
    feedback: str = "graded"  # graded | binary | pairwise (which of two episodes is closer to the wish)
    # pairwise: how many pairs of the intent.episodes drawn are compared (BradleyTerryLoss learns); null: 300. Null,
    # not 300, so that configs saved before pairwise feedback existed compare equal to today's.
    pairs: Optional[int] = None
    snippet_length: Optional[int] = None  # train on random snippets of this many steps (Pong: 50)
    features: Any = "observation"  # a featuriser the registration names, "vae" (pixels), or a _target_
    score_file: Optional[str] = None  # a real user's scores: CSV episode_id,score or JSON {"id": score}
    # The simulated user's errors, for robustness studies: {flip_probability, score_std, skip_probability}
    # (FeedbackNoise; each 0 when left out). Null (no noise), not a node of zeros, so that earlier configs compare equal.
    noise: Any = None
    hidden_size: int = 64
    updates: int = 3000
    batch_size: int = 64
    lr: float = 0.001  # the authors' code; the paper's table says 0.0001 with clipping 10
    weight_decay: float = 0.00000001
    grad_clip: Optional[float] = None
    resume: bool = True  # continue an interrupted run from checkpoints/intent_progress.pt
    checkpoint_every: int = 500
    # Any LossModule taking the intent model as first argument; other keys are its keyword arguments
    # (RUDDERLoss's own defaults — delta 3, weights 1 / 0.1 / 0.1 — live in its signature).
    loss: Any = field(default_factory=lambda: {"_target_": "torchrl_fusion.objectives.RUDDERLoss"})

    def __post_init__(self):
        _seed("intent", seed=self.seed)
        from torchrl_fusion.feedback import FEEDBACK_TYPES

        episodes_to_label(self.episodes, None)  # the form only: the storage's size is not known yet
        _positive(
            "intent",
            hidden_size=self.hidden_size,
            updates=self.updates,
            batch_size=self.batch_size,
            lr=self.lr,
            checkpoint_every=self.checkpoint_every,
        )
        if self.noise is not None:
            from torchrl_fusion.feedback import FeedbackNoise

            if not isinstance(self.noise, dict):
                raise ConfigError(f"intent.noise must be a mapping (FeedbackNoise's fields), got {self.noise!r}.")
            try:
                FeedbackNoise(**self.noise)
            except (TypeError, ValueError) as err:
                raise ConfigError(f"intent.noise: {err}") from None
        if self.pairs is not None:
            _positive("intent", pairs=self.pairs)
            if self.feedback != "pairwise":
                raise ConfigError(f"intent.pairs = {self.pairs} counts comparisons: it needs intent.feedback=pairwise.")
        _non_negative("intent", weight_decay=self.weight_decay)
        if self.feedback == "pairwise" and (self.score_file or self.snippet_length):
            raise ConfigError(
                "intent.feedback=pairwise compares whole stored episodes drawn for the simulated user: it takes no "
                "intent.score_file (scores, not comparisons) and no intent.snippet_length."
            )
        if self.feedback not in FEEDBACK_TYPES:
            raise ConfigError(f"intent.feedback must be one of {FEEDBACK_TYPES}, got {self.feedback!r}.")
        if self.snippet_length is not None:
            _positive("intent", snippet_length=self.snippet_length)
        if not isinstance(self.loss, dict) or "_target_" not in self.loss:
            raise ConfigError(f"intent.loss must be a node with a _target_ (a LossModule), got {self.loss!r}.")


def episodes_to_label(
    episodes, available: int | None, what: str = "intent.episodes", where: str = "the trajectory storage"
) -> int | None:
    """The number of stored episodes that ``episodes`` (``intent.episodes``: a count, ``"all"``, or a fraction in
    (0, 1]) asks for among ``available`` ones.

    With ``available=None`` only the form is checked. Raises :class:`ConfigError` (one line, naming the setting and
    the count) for a bad form or a count the storage cannot give.

    Examples:
        >>> episodes_to_label("all", 440), episodes_to_label(0.5, 440), episodes_to_label(400, 440)
        (440, 220, 400)
    """
    form = f"{what} must be a count >= 1, 'all' or a fraction in (0, 1], got {episodes!r}."
    if isinstance(episodes, bool) or not (isinstance(episodes, (int, float)) or episodes == "all"):
        raise ConfigError(form)
    if episodes == "all":
        count = available
    elif isinstance(episodes, float):  # a fraction of what is stored (1.0: all of it)
        if not 0.0 < episodes <= 1.0:
            raise ConfigError(form)
        count = None if available is None else max(1, round(episodes * available))
    elif episodes < 1:
        raise ConfigError(form)
    else:
        count = int(episodes)
    if available is not None and (count > available or available < 1):
        raise ConfigError(
            f"{what} = {episodes!r} asks for {count} episodes but {where} holds {available}; ask for at most "
            f"{available}, {what.split('.')[0]}.episodes=all, or a fraction such as {what.split('.')[0]}.episodes=0.9."
        )
    return count


@dataclass
class MorlConfig:
    """The MORL baseline: ``α·r_env + (1−α)·r_h`` on the stored transitions, a new DQN trained offline."""

    seed: int = 0
    alpha: float = 0.5
    updates: int = 6000
    batch_size: int = 128
    lr: float = 0.001

    def __post_init__(self):
        _seed("morl", seed=self.seed)
        if not 0.0 <= self.alpha <= 1.0:
            raise ConfigError(f"morl.alpha must lie in [0, 1], got {self.alpha}.")
        _positive("morl", updates=self.updates, batch_size=self.batch_size, lr=self.lr)


PAPER_FUSION = {"t_task": 0.4, "t_min": 1.0, "t_max": 10.0, "eta": 0.0, "slope": 1.0}
"""The paper's fusion settings (Table 2's caption; slope 1): what a null setting means with ``fusion.calibrate=false``."""

FUSION_SETTINGS = tuple(PAPER_FUSION)

INTENT_VALUES = ("rudder", "task_continuation")
"""What ``fusion.intent_values`` may name (:func:`torchrl_fusion.pipeline.intent.load_fusion_intent`)."""

SELECTIONS = ("rules", "predicted")
"""How ``fusion.calibration.select`` chooses a setting (:mod:`torchrl_fusion.pipeline.calibration`)."""

RETENTION_ESTIMATORS = ("joint", "task_copy")
"""What ``fusion.calibration.retention_estimator`` may name (:func:`torchrl_fusion.calibration.predicted_front`)."""


@dataclass
class CalibrationRules:
    """The constants of :func:`torchrl_fusion.calibration.calibrate_fusion`'s rules (its docstring gives the reasoning)."""

    task_entropy: float = DEFAULT_RULES["task_entropy"]
    intent_decides: float = DEFAULT_RULES["intent_decides"]
    task_decides: float = DEFAULT_RULES["task_decides"]
    slope_factor: float = DEFAULT_RULES["slope_factor"]
    eta_rule: str = DEFAULT_RULES["eta_rule"]  # zero | midpoint
    # "predicted" (the default): among the rules at other quantiles (calibration.CANDIDATE_QUANTILES), the one with the
    # largest predicted intent gain whose fitted-Q predicted retention keeps retention_budget at its interval's lower
    # end, else the rules' own (calibration.choose_by_prediction). "rules": the rules' own setting above.
    select: str = "predicted"
    retention_budget: float = 0.95
    fitted_updates: int = 3000  # the fitted Q evaluation's updates (calibration.fitted_policy_value(s))
    # The predicted retention's discount (null: the task's γ; 1 with prediction_horizon).
    prediction_gamma: Optional[float] = None
    # "joint": every candidate and the task's greedy policy in one fitted Q evaluation (calibration.fitted_policy_values:
    # small networks from scratch on flattened observations, prediction_fits each). "task_copy": one fit per candidate from a
    # copy of the task's Q-network (any observation; ~25x slower). results/prediction/ compares them.
    retention_estimator: str = "joint"
    prediction_fits: int = 3
    prediction_horizon: Optional[int] = None  # joint: the return within this many steps instead of the discounted one
    # How a candidate's adherence is predicted: "fitted" (the default: r' valued following the candidate, by one more
    # joint fitted Q evaluation; joint estimator only) or "first_order" (Q' one step at a time along the stored states).
    # Chosen on tuning fronts (results/prediction/README.md): it ranks the measured candidates better on 6 of 7.
    adherence_estimator: str = "fitted"

    def __post_init__(self):
        if self.select not in SELECTIONS:
            raise ConfigError(f"fusion.calibration.select must be one of {list(SELECTIONS)}, got {self.select!r}.")
        _finite("fusion.calibration", retention_budget=self.retention_budget)
        if not 0.0 < self.retention_budget <= 1.5:
            raise ConfigError(f"fusion.calibration.retention_budget must lie in (0, 1.5], got {self.retention_budget}.")
        _positive("fusion.calibration", fitted_updates=self.fitted_updates, prediction_fits=self.prediction_fits)
        if self.retention_estimator not in RETENTION_ESTIMATORS:
            raise ConfigError(
                f"fusion.calibration.retention_estimator must be one of {list(RETENTION_ESTIMATORS)}, got "
                f"{self.retention_estimator!r}."
            )
        if self.adherence_estimator not in ADHERENCE_ESTIMATORS:
            raise ConfigError(
                f"fusion.calibration.adherence_estimator must be one of {list(ADHERENCE_ESTIMATORS)}, got "
                f"{self.adherence_estimator!r}."
            )
        if self.adherence_estimator == "fitted" and self.retention_estimator != "joint":
            raise ConfigError(
                "fusion.calibration.adherence_estimator=fitted (the default) needs retention_estimator=joint; with "
                f"retention_estimator={self.retention_estimator} set fusion.calibration.adherence_estimator=first_order."
            )
        if self.prediction_horizon is not None:
            _positive("fusion.calibration", prediction_horizon=self.prediction_horizon)
            if self.retention_estimator != "joint":
                raise ConfigError("fusion.calibration.prediction_horizon needs retention_estimator=joint.")
        if self.prediction_gamma is not None and not 0.0 < self.prediction_gamma <= 1.0:
            raise ConfigError(
                f"fusion.calibration.prediction_gamma must lie in (0, 1] or be null, got {self.prediction_gamma}."
            )
        for name in ("task_entropy", "intent_decides", "task_decides"):
            if not 0.0 < getattr(self, name) < 1.0:
                raise ConfigError(f"fusion.calibration.{name} must lie in (0, 1), got {getattr(self, name)}.")
        _positive("fusion.calibration", slope_factor=self.slope_factor)
        if self.eta_rule not in ("zero", "midpoint"):
            raise ConfigError(f"fusion.calibration.eta_rule must be 'zero' or 'midpoint', got {self.eta_rule!r}.")
        _finite("fusion.calibration", slope_factor=self.slope_factor)


@dataclass
class FusionConfig:
    """Fusion settings. A null temperature, ``η`` or slope is chosen from the stored data by
    :func:`torchrl_fusion.calibration.calibrate_fusion` (``calibrate: true``, the default) or is the paper's
    (:data:`PAPER_FUSION`, ``calibrate: false``); a number given here always wins."""

    calibrate: bool = True
    calibration: CalibrationRules = field(default_factory=CalibrationRules)
    t_task: Optional[float] = None
    t_min: Optional[float] = None
    t_max: Optional[float] = None
    eta: Optional[float] = None
    slope: Optional[float] = None
    static_temperature: Optional[float] = None  # null: T_max / 2, the paper's best static setting
    operator: Any = "geometric"  # a registered operator name, or a _target_ to a FusionOperator
    # Restart the intent model every N steps at run time (transforms.IntentWindow): "snippet" (the default) uses
    # intent.snippet_length, the length it was trained on (none when trained on whole episodes); null: never; or N.
    intent_window: Any = "snippet"
    # Which intent values the fusion reads: "rudder" (the intent model's Q', the paper's) or "task_continuation"
    # (r' re-evaluated under the task's greedy policy by fitted Q evaluation, calibration.fit_continuation_intent;
    # fitted once from the stored episodes and kept as checkpoints/intent_continuation.pt).
    intent_values: str = "rudder"
    continuation_updates: int = 3000

    def __post_init__(self):
        if self.intent_values not in INTENT_VALUES:
            raise ConfigError(f"fusion.intent_values must be one of {list(INTENT_VALUES)}, got {self.intent_values!r}.")
        _positive("fusion", continuation_updates=self.continuation_updates)
        window = self.intent_window
        if (
            window is not None
            and window != "snippet"
            and (isinstance(window, bool) or not isinstance(window, int) or window < 1)
        ):
            raise ConfigError(f"fusion.intent_window must be 'snippet', null or a whole number >= 1, got {window!r}.")
        _finite("fusion", t_task=self.t_task, t_min=self.t_min, t_max=self.t_max, eta=self.eta, slope=self.slope)
        for name in ("t_task", "t_min", "t_max", "slope", "static_temperature"):
            if getattr(self, name) is not None:
                _positive("fusion", **{name: getattr(self, name)})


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


@dataclass
class LabelConfig:
    """The labelling app (``recipes/label.py``): a person scores stored episodes in a browser."""

    host: str = "127.0.0.1"
    port: int = 8000
    # The Host names the app answers to (DNS-rebinding defence); null: 127.0.0.1 and localhost for a loopback host, the
    # host itself otherwise. Required when host serves every interface (0.0.0.0): the names annotators will type.
    allowed_hosts: Optional[List[str]] = None
    episodes: Optional[int] = None  # the queue's length; null: intent.episodes (the intent stage's draw, in its order)
    score_min: float = 0.0  # the graded slider's range (binary feedback scores 0 = bad, 1 = good)
    score_max: float = 1.0
    max_frames: int = 300  # longer episodes are shown every k-th step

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
        _positive("label", max_frames=self.max_frames)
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


def validate(config) -> dict:
    """A composed config (``DictConfig`` or dict) checked against :class:`PipelineConfig`, as a plain dict.

    Raises:
        ConfigError: an unknown key, a value of the wrong type, or a value out of range — naming the setting.
    """
    try:
        schema = OmegaConf.structured(PipelineConfig)
        # As plain containers: a DictConfig that hydra composed carries flags that let `+section.new_key` through
        # the schema's merge; a plain dict does not.
        plain = OmegaConf.to_container(config, resolve=False) if OmegaConf.is_config(config) else config
        merged = OmegaConf.merge(schema, plain)
        OmegaConf.to_object(merged)  # runs every section's __post_init__ checks
        return OmegaConf.to_container(merged, resolve=True)
    except ConfigError:
        raise
    except ConfigKeyError as err:
        raise ConfigError(unknown_key(err, PipelineConfig)) from None
    except (OmegaConfBaseException, HydraException, ValueError) as err:
        raise ConfigError(one_line(err)) from None


def composition_error(err: BaseException) -> ConfigError:
    """Hydra's error composing a config (an override that does not parse or merge, a config group option or file
    that does not exist) as one line, with the nearest keys for an unknown one."""
    unknown = key_error_in(err)
    return ConfigError(one_line(err) + (nearest_keys(unknown, PipelineConfig)[1] if unknown is not None else ""))


def load_config(name: str | Path = "config", overrides: Sequence[str] = ()) -> dict:
    """Composes a config with hydra (``name`` in :mod:`torchrl_fusion.configs`, or a YAML path) and validates it.

    A YAML path may start from the package's configs or from configs beside it through its ``defaults`` list
    (``- /quickstart@_here_``: the package's quickstart; the file's own folder's parent is on the search path too,
    so ``results/<table>/<run>.yaml`` can start from ``- /grid/task@_here_``).

    Args:
        name (str or path): ``"config"`` (grid), ``"quickstart"``, or a YAML file.
        overrides (sequence of str): hydra overrides, ``section.key=value`` (``+key=value`` is not allowed: the
            schema has every key), ``env=highway`` for a config group.

    Raises:
        ConfigError: naming the key, the file or the setting that is wrong.
    """
    path = Path(name)
    if path.suffix in (".yaml", ".yml"):
        if not path.exists():
            raise ConfigError(f"no config file {path}.")
        config_dir, config_name = path.resolve().parent, path.stem
        search = [f"file://{config_dir.parent}", CONFIG_SEARCH_PATH]
    else:
        config_dir, config_name = CONFIG_DIR, str(name)
        search = [CONFIG_SEARCH_PATH]
        if not (CONFIG_DIR / f"{config_name}.yaml").exists():
            available = sorted(p.stem for p in CONFIG_DIR.glob("*.yaml"))
            raise ConfigError(
                f"no config {config_name!r} in torchrl_fusion/configs; available: {available}, or a YAML path."
            )
    GlobalHydra.instance().clear()
    try:
        with initialize_config_dir(config_dir=str(config_dir), version_base=None):
            composed = compose(
                config_name=config_name, overrides=[*overrides, f"hydra.searchpath=[{','.join(search)}]"]
            )
    except (OmegaConfBaseException, HydraException, yaml.YAMLError) as err:  # YAML: e.g. a !!python tag, refused
        raise composition_error(err) from None
    finally:
        GlobalHydra.instance().clear()
    composed = (
        OmegaConf.masked_copy(composed, [k for k in composed if k != "hydra"]) if "hydra" in composed else composed
    )
    return validate(composed)


def apply_overrides(config: dict, overrides: Sequence[str]) -> dict:
    """A validated copy of ``config`` with ``section.key=value`` overrides (values parsed as YAML).

    For configs already composed (in tests and in the reproduction driver); the recipes take overrides through hydra.
    """
    merged = OmegaConf.create(config)
    for override in overrides:
        if "=" not in override:
            raise ConfigError(f"override {override!r} must look like section.key=value.")
        key, raw = override.split("=", 1)
        OmegaConf.update(merged, key, yaml.safe_load(raw), merge=False, force_add=True)
    return validate(merged)


def save_config(config: dict, path: str | Path) -> None:
    Path(path).write_text(yaml.safe_dump(config, sort_keys=False))
