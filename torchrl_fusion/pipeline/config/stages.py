"""The schema of the sections the training stages read: ``run``, ``env``, ``task``, ``vae``, ``intent``, ``morl``."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, List, Optional

from omegaconf import MISSING

from torchrl_fusion.pipeline.config.checks import ConfigError, _non_negative, _positive, _seed

__all__ = [
    "DEFAULT_PAIRS",
    "EPISODE_FORMATS",
    "EnvConfig",
    "EpisodeSource",
    "IntentConfig",
    "LOGGERS",
    "METHODS",
    "MorlConfig",
    "RunConfig",
    "TaskConfig",
    "VAEConfig",
    "episodes_to_label",
    "user_labels_file",
]


METHODS = ("dqn", "rudder", "morl", "static", "dynamic", "product", "mixture", "entropy_threshold", "entropy_weighted")


LOGGERS = ("csv", "tensorboard", "wandb")


DEFAULT_PAIRS = 300  # intent.pairs when null: comparisons a person can answer in a sitting


@dataclass
class RunConfig:
    """Where a run lives: ``dir`` (every stage reads and writes it), the logger, and inherited run dirs."""

    dir: str = "runs/default"
    logger: str = "csv"  # csv | tensorboard | wandb (torchrl.record.loggers; the latter two when installed)
    inherit: List[str] = field(default_factory=list)  # run dirs whose checkpoints / trajectories this run reads
    # torch threads of every stage (torch.set_num_threads); null: torch's default, one per core. On a machine other
    # jobs share, 1 degrades gracefully (docs/own_environment.md, the walk-through's step on shared machines); results depend on it, so a run states it.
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
    # A policy trained elsewhere, personalised instead of training a DQN (docs/own_environment.md, "Bring your own policy"): a state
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
    # A real user's comparisons (intent.feedback=pairwise): CSV first,second,preference or a JSON list of them — the
    # labelling app's labels/comparisons.json.
    pair_file: Optional[str] = None
    # The simulated user's errors, for robustness studies: {flip_probability, score_std, skip_probability}
    # (FeedbackNoise; each 0 when left out). Null (no noise), not a node of zeros, so that earlier configs compare equal.
    noise: Any = None
    # Active selection: {rounds, ensemble, updates} (ActiveSelection; {} for its defaults) chooses the episodes the
    # simulated user scores in rounds, by an ensemble's disagreement; null: at random. Null, not a node, so that
    # earlier configs compare equal.
    active: Any = None
    # Early stopping on held-out labelled examples: {fraction, every} (HeldOut; {} for its defaults) keeps the weights
    # at the lowest loss on the examples held out of training; null: every example trains, the last weights are kept.
    # Null, not a node, so that earlier configs compare equal.
    holdout: Any = None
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
        from torchrl_fusion.feedback import FEEDBACK_TYPES, ActiveSelection, FeedbackNoise
        from torchrl_fusion.objectives import HeldOut

        episodes_to_label(self.episodes, None)  # the form only: the storage's size is not known yet
        _positive(
            "intent",
            hidden_size=self.hidden_size,
            updates=self.updates,
            batch_size=self.batch_size,
            lr=self.lr,
            checkpoint_every=self.checkpoint_every,
        )
        _checked_node("intent.noise", self.noise, FeedbackNoise)
        _checked_node("intent.active", self.active, ActiveSelection)
        _checked_node("intent.holdout", self.holdout, HeldOut)
        if self.holdout is not None and self.holdout.get("criterion") == "ranking" and self.feedback == "pairwise":
            raise ConfigError(
                "intent.holdout.criterion=ranking ranks held-out scored episodes: it takes graded or binary feedback "
                "(pairwise comparisons: criterion=loss)."
            )
        if self.active is not None and (self.feedback == "pairwise" or self.score_file or self.pair_file):
            raise ConfigError(
                "intent.active chooses the episodes the simulated user scores (graded or binary): it takes no "
                "pairwise feedback, intent.score_file or intent.pair_file."
            )
        if self.pairs is not None:
            _positive("intent", pairs=self.pairs)
            if self.feedback != "pairwise":
                raise ConfigError(f"intent.pairs = {self.pairs} counts comparisons: it needs intent.feedback=pairwise.")
        _non_negative("intent", weight_decay=self.weight_decay)
        if self.feedback == "pairwise" and (self.score_file or self.snippet_length):
            raise ConfigError(
                "intent.feedback=pairwise compares whole stored episodes: it takes no intent.score_file (scores, not "
                "comparisons: give intent.pair_file) and no intent.snippet_length."
            )
        if self.pair_file and self.feedback != "pairwise":
            raise ConfigError(
                f"intent.pair_file = {self.pair_file} holds comparisons: it needs intent.feedback=pairwise "
                "(scores of single episodes go in intent.score_file)."
            )
        if self.feedback not in FEEDBACK_TYPES:
            raise ConfigError(f"intent.feedback must be one of {FEEDBACK_TYPES}, got {self.feedback!r}.")
        if self.snippet_length is not None:
            _positive("intent", snippet_length=self.snippet_length)
        if not isinstance(self.loss, dict) or "_target_" not in self.loss:
            raise ConfigError(f"intent.loss must be a node with a _target_ (a LossModule), got {self.loss!r}.")


def _checked_node(what: str, node, schema) -> None:
    """A mapping of ``schema``'s fields (or null), checked by building it: a ConfigError naming ``what`` otherwise."""
    if node is None:
        return
    if not isinstance(node, dict):
        raise ConfigError(f"{what} must be a mapping ({schema.__name__}'s fields), got {node!r}.")
    try:
        schema(**node)
    except (TypeError, ValueError) as err:
        raise ConfigError(f"{what}: {err}") from None


def user_labels_file(intent: dict) -> str | None:
    """The file of a real user's labels the intent stage reads (``intent.score_file`` or ``intent.pair_file``), or
    None when the simulated user answers. Such a file can change under the same path: a stage reading it always runs.
    """
    return intent.get("score_file") or intent.get("pair_file")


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
