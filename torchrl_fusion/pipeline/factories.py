"""Builders shared by the recipes: the env registration, envs, Q-networks, the intent model, loss, shaping and wish.

Nothing here names an environment: what differs between environments comes from the
:class:`~torchrl_fusion.envs.EnvRegistration` that ``env.registration`` instantiates.
"""

from __future__ import annotations

import functools
import json

import torch
from hydra.errors import InstantiationException
from hydra.utils import instantiate
from torch import nn
from torchrl.data import Categorical, OneHot
from torchrl.envs import EnvBase, TransformedEnv
from torchrl.envs.utils import ExplorationType
from torchrl.modules import MLP, QValueActor

from torchrl_fusion.envs.registration import EnvRegistration, IntentFeatures
from torchrl_fusion.evaluation import collect_episodes
from torchrl_fusion.modules import VAE, IntentKeys, IntentLSTM
from torchrl_fusion.pipeline.config import ConfigError
from torchrl_fusion.pipeline.fusion_settings import FusionTransforms
from torchrl_fusion.pipeline.targets import check_targets
from torchrl_fusion.transforms import RewardShaping

__all__ = [
    "action_spec",
    "build",
    "build_env",
    "greedy_episodes",
    "make_collector",
    "make_env",
    "make_intent_loss",
    "make_intent_model",
    "make_q_network",
    "make_qvalue_actor",
    "make_reward_shaping",
    "observation_key",
    "registration",
    "uses_vae",
]


def build(node, what: str, *args, kinds: tuple, **kwargs):
    """``hydra.utils.instantiate(node, *args, **kwargs)`` into plain Python containers, once every ``_target_`` in
    ``node`` is known to build ``kinds`` (:func:`~torchrl_fusion.pipeline.targets.check_targets`: the configs' trust
    boundary), with an error naming the setting when the target cannot be imported or called."""
    check_targets(node, what, kinds)
    try:
        return instantiate(node, *args, _convert_="all", **kwargs)
    except InstantiationException as err:
        cause = err.__cause__ or err
        raise ConfigError(f"{what}: cannot instantiate {node.get('_target_')!r}: {cause}") from None


@functools.lru_cache(maxsize=16)
def _registration(node: str) -> EnvRegistration:
    registration = build(json.loads(node), "env.registration", kinds=(EnvRegistration,))
    if not isinstance(registration, EnvRegistration):
        raise ConfigError(
            f"env.registration's _target_ must return an EnvRegistration, got {type(registration).__name__}."
        )
    return registration


def registration(config: dict) -> EnvRegistration:
    """The :class:`~torchrl_fusion.envs.EnvRegistration` of ``config["env"]["registration"]`` (built once per process)."""
    return _registration(json.dumps(config["env"]["registration"], sort_keys=True))


def observation_key(config: dict):
    """The observation the task network reads (the env's specs probed first: they may settle it)."""
    return registration(config).probe().observation_key


def make_env(config: dict, *, num_envs: int, seed: int) -> EnvBase:
    """A batched env of ``num_envs`` sub-environments of ``config``'s registration, seeded."""
    return registration(config).make_env(num_envs, seed)


def action_spec(config: dict) -> Categorical | OneHot:
    """The (unbatched) action spec of ``config``'s environment, in the env's own encoding."""
    reg = registration(config)
    return OneHot(reg.num_actions) if reg.action_space == "one_hot" else Categorical(reg.num_actions)


class FloatObservation(nn.Module):
    """Casts an integer observation to float for the default network: ``uint8`` (an image) to ``[0, 1]``, any other
    integer type as it is.

    Examples:
        >>> FloatObservation(torch.uint8)(torch.tensor([0, 255], dtype=torch.uint8))
        tensor([0., 1.])
    """

    def __init__(self, dtype: torch.dtype) -> None:
        super().__init__()
        self.scale = 1.0 / 255.0 if dtype == torch.uint8 else 1.0

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        return observation.float() * self.scale


def make_q_network(config: dict) -> nn.Module:
    """``task.network`` if given, else the registration's network, else an MLP (``task.hidden``, ReLU)."""
    reg = registration(config)
    if config["task"].get("network") is not None:
        return build(
            config["task"]["network"],
            "task.network",
            kinds=(nn.Module,),
            num_actions=reg.num_actions,
            observation_shape=tuple(reg.observation_shape),
        )
    if reg.q_network is not None:
        return reg.q_network(reg.num_actions)
    # in_features given explicitly: a lazy first layer cannot be shipped to collector workers before its first call.
    mlp = MLP(
        in_features=int(reg.observation_shape.numel()),
        out_features=reg.num_actions,
        num_cells=list(config["task"]["hidden"]),
        activation_class=nn.ReLU,
    )
    layers = [] if reg.observation_dtype.is_floating_point else [FloatObservation(reg.observation_dtype)]
    if len(reg.observation_shape) > 1:
        layers.append(nn.Flatten(-len(reg.observation_shape)))
    return nn.Sequential(*layers, mlp) if layers else mlp


def make_qvalue_actor(config: dict, network: nn.Module | None = None) -> QValueActor:
    """A greedy ``QValueActor`` (writes ``"action_value"``), masking illegal actions."""
    network = network if network is not None else make_q_network(config)
    return QValueActor(
        network,
        in_keys=[observation_key(config)],
        spec=action_spec(config),
        action_mask_key=registration(config).action_mask_key,
    )


def uses_vae(config: dict) -> bool:
    """Whether the intent model reads its features through the VAE (``intent.features=vae``)."""
    return config["intent"]["features"] == "vae"


def make_intent_model(config: dict, vae: VAE | None = None) -> IntentLSTM:
    """The intent model on the features named by ``intent.features``.

    ``"observation"``: the env's flattened observation; a name the registration declares (the grid's
    ``"cell_onehot"``); ``"vae"``: the latent mean of the pretrained VAE on the registration's observation (pixels,
    as in the paper); or a ``_target_`` returning an :class:`~torchrl_fusion.envs.IntentFeatures`.
    """
    intent_cfg = config["intent"]
    reg = registration(config)
    features = intent_cfg["features"]
    common = dict(hidden_size=intent_cfg["hidden_size"], action_space=reg.action_space)
    if features == "vae":
        if vae is None:
            raise ConfigError("intent.features = 'vae' needs a trained VAE (run train_vae first).")
        return IntentLSTM(
            vae.latent_dim,
            reg.num_actions,
            feature_extractor=vae.mean_encoder(),
            keys=IntentKeys(observation=reg.probe().observation_key),
            **common,
        )
    spec = (
        build(features, "intent.features", kinds=(IntentFeatures,))
        if isinstance(features, dict)
        else reg.features(features)
    )
    return IntentLSTM(
        spec.num_features,
        reg.num_actions,
        feature_extractor=spec.module,
        keys=IntentKeys(observation=spec.observation_key, extra_observations=tuple(spec.extra_keys)),
        **common,
    )


_SCORE_LOSS = "torchrl_fusion.objectives.RUDDERLoss"


_PAIR_LOSS = "torchrl_fusion.objectives.BradleyTerryLoss"


def make_intent_loss(config: dict, model: IntentLSTM):
    """The loss module of ``intent.loss`` (a ``_target_``, default ``RUDDERLoss``), given the model as first argument.

    Pairwise feedback (``intent.feedback=pairwise``) learns from pairs, not scores: the default ``RUDDERLoss`` is
    then :class:`~torchrl_fusion.objectives.BradleyTerryLoss` with the same keyword arguments."""
    node = dict(config["intent"]["loss"])
    if config["intent"]["feedback"] == "pairwise" and node.get("_target_") == _SCORE_LOSS:
        node["_target_"] = _PAIR_LOSS
    return build(node, "intent.loss", model, kinds=(nn.Module,))


def build_env(config: dict, num_envs: int, seed: int, fusion: FusionTransforms | None = None) -> EnvBase:
    """Top-level (picklable) env factory for collector workers; ``fusion`` adds the fused actor's transforms."""
    env = make_env(config, num_envs=num_envs, seed=seed)
    if fusion is None:
        return env
    transforms = fusion.build()
    if isinstance(env, TransformedEnv):  # e.g. Pong's ObservationNorm: one transform stack, not nested envs
        env.append_transform(transforms)
        return env
    return TransformedEnv(env, transforms)


def make_collector(config: dict, policy, *, num_envs: int, seed: int, fusion: FusionTransforms | None = None, **kwargs):
    """A torchrl ``Collector`` — or, with ``env.num_workers > 1``, a ``MultiSyncCollector`` whose workers each
    step ``num_envs / num_workers`` sub-environments (seeded ``seed + 1000·i``).

    Measured on 2 cores (benchmarks/): Highway's simulator gains nothing from a ``ParallelEnv`` (×1.04), but
    2.08× from two collector workers; so that is how the recipes scale.
    """
    from torchrl.collectors import Collector, MultiSyncCollector

    workers = int(config["env"]["num_workers"])
    kwargs.setdefault("auto_register_policy_transforms", False)
    if workers <= 1:
        return Collector(build_env(config, num_envs, seed, fusion), policy, **kwargs)
    per_worker = max(1, num_envs // workers)
    factories = [functools.partial(build_env, config, per_worker, seed + 1000 * i, fusion) for i in range(workers)]
    kwargs.pop("auto_register_policy_transforms")
    return MultiSyncCollector(factories, policy, **kwargs)


@torch.no_grad()
def greedy_episodes(
    config: dict, policy, *, episodes: int, seed: int, num_envs: int, fusion: FusionTransforms | None = None
) -> list:
    """``episodes`` complete greedy episodes of ``policy`` on ``min(num_envs, episodes)`` sub-environments seeded from
    ``seed``, a fixed quota of first complete episodes per sub-environment
    (:func:`~torchrl_fusion.evaluation.collect_episodes`); ``fusion`` as for :func:`build_env`."""
    num_envs = min(num_envs, episodes)
    collector = make_collector(
        config,
        policy,
        num_envs=num_envs,
        seed=seed,
        fusion=fusion,
        frames_per_batch=num_envs * 50,
        total_frames=-1,
        exploration_type=ExplorationType.DETERMINISTIC,
    )
    return collect_episodes(collector, episodes)


def make_reward_shaping(config: dict, weight: float = 1.0) -> RewardShaping | None:
    """The task DQN's training-reward :class:`~torchrl_fusion.transforms.RewardShaping` (``task.shaping``), or ``None``.

    ``task.shaping`` is ``null`` or a node ``{_target_: torchrl_fusion.transforms.RewardShaping, term: ..., scale: ...}``
    (the term a ``_partial_`` node of a transition → tensor callable). ``weight`` multiplies the scale: MORL passes
    its α, so that its ``α·r_env`` part is shaped as the task DQN's reward was.
    """
    shaping = config["task"].get("shaping")
    if not shaping:
        return None
    if not isinstance(shaping, dict) or "_target_" not in shaping:
        raise ConfigError(f"task.shaping must be null or a node with a _target_ (a RewardShaping), got {shaping!r}.")
    transform = build(shaping, "task.shaping", kinds=(RewardShaping,))
    if not isinstance(transform, RewardShaping):
        raise ConfigError(f"task.shaping's _target_ must build a RewardShaping, got {type(transform).__name__}.")
    transform.scale *= weight
    return transform
