"""Builders shared by the recipes: environments, Q-networks, the intent model, loss and fusion settings."""
from __future__ import annotations

import functools
import importlib

import torch
from torch import nn
from torchrl.data import Categorical
from torchrl.envs import Compose, EnvBase, InitTracker, ObservationNorm, SerialEnv, TransformedEnv
from torchrl.modules import MLP, QValueActor

from torchrl_fusion.envs import CellRectangle, GridNavigationEnv, PongEnv, make_highway_env
from torchrl_fusion.envs.pong import PONG_OBSERVATION_SCALE
from torchrl_fusion.modules import IntentLSTM, VAE
from torchrl_fusion.transforms import DynamicTemperature, RewardShaping

__all__ = [
    "NUM_ACTIONS",
    "make_env",
    "observation_key",
    "make_q_network",
    "make_qvalue_actor",
    "make_intent_model",
    "make_intent_loss",
    "import_object",
    "fusion_transforms",
    "build_env",
    "make_collector",
    "make_reward_shaping",
]

NUM_ACTIONS = {"grid": 4, "pong": 3, "highway": 5}
OBSERVATION_SIZES = {"grid": 4, "pong": 7, "highway": 26}  # the "observation" vectors (grid: agent and target coordinates)


def observation_key(config: dict) -> str:
    """The observation the task network and the intent model read."""
    if config["env"]["name"] == "grid" and config["env"].get("observation", "coordinates") == "pixels":
        return "pixels"
    return "observation"


def make_env(config: dict, *, num_envs: int, seed: int) -> EnvBase:
    """A batched env of ``num_envs`` sub-environments for ``config["env"]``, seeded."""
    env_cfg = config["env"]
    name = env_cfg["name"]
    if name == "grid":
        grid = dict(env_cfg.get("grid", {}))
        for key in ("start", "target"):
            if key == "start" and isinstance(grid.get(key), dict):  # {x_min, x_max, y_min, y_max}: a random cell of it
                grid[key] = CellRectangle(**grid[key])
            elif grid.get(key) is not None:
                grid[key] = tuple(grid[key])
        pixels = env_cfg.get("observation", "coordinates") == "pixels"
        return GridNavigationEnv(batch_size=[num_envs], pixels=pixels, coordinates=True, seed=seed, **grid)
    if name == "pong":
        env = PongEnv(batch_size=[num_envs], seed=seed, **env_cfg.get("pong", {}))
        # Raw PLE values (pixels, px/s) rescaled to O(1): the task DQN learns with it, not without (REPRODUCTION.md).
        scale = 1.0 / torch.tensor(PONG_OBSERVATION_SCALE)
        return TransformedEnv(env, ObservationNorm(loc=torch.zeros_like(scale), scale=scale, in_keys=["observation"]))
    if name == "highway":
        factories = [functools.partial(make_highway_env, seed=seed + i, config=env_cfg.get("highway")) for i in range(num_envs)]
        return SerialEnv(num_envs, factories)
    raise ValueError(f"unknown env {name!r}.")


class _GridCNN(nn.Module):
    """The paper's DQN CNN for 40×40 frames: channels 32/64/64, kernels 11/5/3, strides 2/2/1, FC 512."""

    def __init__(self, num_actions: int) -> None:
        super().__init__()
        self.net = nn.Sequential(
            nn.Conv2d(1, 32, 11, 2), nn.ReLU(), nn.Conv2d(32, 64, 5, 2), nn.ReLU(), nn.Conv2d(64, 64, 3, 1), nn.ReLU(),
            nn.Flatten(), nn.Linear(64 * 4 * 4, 512), nn.ReLU(), nn.Linear(512, num_actions),
        )

    def forward(self, pixels: torch.Tensor) -> torch.Tensor:
        batch = pixels.shape[:-3]
        return self.net(pixels.reshape(-1, *pixels.shape[-3:])).reshape(*batch, -1)


def make_q_network(config: dict) -> nn.Module:
    """MLP 256-512-512 (ReLU) on vectors, or the paper's CNN on the grid's pixels."""
    num_actions = NUM_ACTIONS[config["env"]["name"]]
    if observation_key(config) == "pixels":
        return _GridCNN(num_actions)
    # in_features given explicitly: a lazy first layer cannot be shipped to collector workers before its first call.
    return MLP(in_features=OBSERVATION_SIZES[config["env"]["name"]], out_features=num_actions,
               num_cells=list(config["task"].get("hidden", [256, 512, 512])), activation_class=nn.ReLU)


def action_spec(config: dict) -> Categorical:
    """The (unbatched) categorical action spec of ``config``'s environment."""
    return Categorical(NUM_ACTIONS[config["env"]["name"]])


def make_qvalue_actor(config: dict, network: nn.Module | None = None) -> QValueActor:
    """A greedy ``QValueActor`` (writes ``"action_value"``), masking illegal actions."""
    network = network if network is not None else make_q_network(config)
    return QValueActor(network, in_keys=[observation_key(config)], spec=action_spec(config), action_mask_key="action_mask")


class GridCellOneHot(nn.Module):
    """The grid agent's cell ``(x, y)`` as a one-hot over the ``grid_size²`` cells.

    A tabular state featuriser: with it the RUDDER cell's input (one tanh layer) can single out any set
    of cells, e.g. a rectangular region, which it cannot do from the two raw coordinates.
    """

    def __init__(self, grid_size: int) -> None:
        super().__init__()
        self.grid_size = int(grid_size)

    def forward(self, position: torch.Tensor) -> torch.Tensor:
        cell = position[..., 0].long() * self.grid_size + position[..., 1].long()
        return nn.functional.one_hot(cell, self.grid_size**2).to(torch.get_default_dtype())


def make_intent_model(config: dict, vae: VAE | None = None) -> IntentLSTM:
    """The intent model on the features named by ``intent.features``.

    ``"observation"``: the env's observation vector (Pong 7, Highway 26, grid 4 coordinates);
    ``"cell_onehot"`` (grid): the agent's cell as a one-hot; ``"vae"`` (grid pixels): the latent mean of
    the pretrained VAE, as in the paper.
    """
    intent_cfg = config["intent"]
    name = config["env"]["name"]
    num_actions = NUM_ACTIONS[name]
    features = intent_cfg.get("features", "vae" if observation_key(config) == "pixels" else "observation")
    if features == "cell_onehot":
        if name != "grid":
            raise ValueError(f"intent.features = 'cell_onehot' needs the grid env, not {name!r}.")
        grid_size = config["env"].get("grid", {}).get("grid_size", 10)
        return IntentLSTM(grid_size**2, num_actions, hidden_size=intent_cfg.get("hidden_size", 64),
                          feature_extractor=GridCellOneHot(grid_size), keys=_intent_keys("position"))
    if features not in ("observation", "vae"):
        raise ValueError(f"intent.features must be 'observation', 'cell_onehot' or 'vae', got {features!r}.")
    if features == "vae":
        if vae is None:
            raise ValueError("the grid's pixel observations need a trained VAE (run train_vae first).")
        return IntentLSTM(vae.latent_dim, num_actions, hidden_size=intent_cfg.get("hidden_size", 64),
                          feature_extractor=vae.mean_encoder(), keys=_intent_keys("pixels"))
    num_features = OBSERVATION_SIZES[name]
    return IntentLSTM(num_features, num_actions, hidden_size=intent_cfg.get("hidden_size", 64))


def _intent_keys(observation: str):
    from torchrl_fusion.modules import IntentKeys

    return IntentKeys(observation=observation)


def import_object(path: str):
    """``"package.module.Name"`` → the object (for loss modules and fusion operators named in configs)."""
    module_name, _, attribute = path.rpartition(".")
    if not module_name:
        raise ValueError(f"{path!r} is not a dotted import path like 'package.module.Name'.")
    try:
        return getattr(importlib.import_module(module_name), attribute)
    except (ImportError, AttributeError) as err:
        raise ValueError(f"cannot import {path!r}: {err}") from None


def make_intent_loss(config: dict, model: IntentLSTM):
    """The loss module named in ``intent.loss.target`` (default ``RUDDERLoss``) with the other ``intent.loss`` keys."""
    loss_cfg = dict(config["intent"].get("loss", {}))
    target = loss_cfg.pop("target", "torchrl_fusion.objectives.RUDDERLoss")
    return import_object(target)(model, **loss_cfg)


def fusion_transforms(config: dict, intent: IntentLSTM) -> Compose:
    """InitTracker + DynamicTemperature + the intent state's primer: what an env needs under the fused actor."""
    return _fusion_transforms(config, intent.hidden_size, intent.keys.state)


def _fusion_transforms(config: dict, hidden_size: int, state_key) -> Compose:
    from torchrl.data import Unbounded
    from torchrl.envs.transforms import TensorDictPrimer

    fusion = config["fusion"]
    return Compose(
        InitTracker(),
        DynamicTemperature(fusion["t_min"], fusion["t_max"], slope=fusion.get("slope", 1.0), eta=fusion.get("eta", 0.0)),
        TensorDictPrimer({state_key: Unbounded(shape=(hidden_size,))}, expand_specs=True),
    )


def build_env(config: dict, num_envs: int, seed: int, fusion_state: tuple | None = None) -> EnvBase:
    """Top-level (picklable) env factory for collector workers; ``fusion_state = (hidden_size, state_key)`` adds
    the fused actor's transforms."""
    env = make_env(config, num_envs=num_envs, seed=seed)
    if fusion_state is None:
        return env
    transforms = _fusion_transforms(config, *fusion_state)
    if isinstance(env, TransformedEnv):  # Pong's ObservationNorm: one transform stack, not nested envs
        env.append_transform(transforms)
        return env
    return TransformedEnv(env, transforms)


def make_collector(config: dict, policy, *, num_envs: int, seed: int, fusion_state: tuple | None = None, **kwargs):
    """A torchrl ``Collector`` — or, with ``env.num_workers > 1``, a ``MultiSyncCollector`` whose workers each
    step ``num_envs / num_workers`` sub-environments (seeded ``seed + 1000·i``).

    Measured on 2 cores (benchmarks/): Highway's simulator gains nothing from a ``ParallelEnv`` (×1.04), but
    2.08× from two collector workers; so that is how the recipes scale.
    """
    from torchrl.collectors import Collector, MultiSyncCollector

    workers = int(config["env"].get("num_workers", 1))
    kwargs.setdefault("auto_register_policy_transforms", False)
    if workers <= 1:
        return Collector(build_env(config, num_envs, seed, fusion_state), policy, **kwargs)
    per_worker = max(1, num_envs // workers)
    factories = [functools.partial(build_env, config, per_worker, seed + 1000 * i, fusion_state) for i in range(workers)]
    kwargs.pop("auto_register_policy_transforms")
    return MultiSyncCollector(factories, policy, **kwargs)


def make_reward_shaping(config: dict, weight: float = 1.0):
    """The task DQN's training-reward :class:`~torchrl_fusion.transforms.RewardShaping` (``task.shaping``), or ``None``.

    ``task.shaping`` is ``null`` or ``{term: <import path of a transition → tensor callable>, scale: <float>}``.
    ``weight`` multiplies the scale: MORL passes its α, so that its ``α·r_env`` part is shaped as the task
    DQN's reward was.
    """
    shaping = config["task"].get("shaping")
    if not shaping:
        return None
    if not isinstance(shaping, dict) or "term" not in shaping or set(shaping) - {"term", "scale"}:
        raise ValueError(f"task.shaping must be null or {{term: <import path>, scale: <float>}}, got {shaping!r}.")
    return RewardShaping(import_object(shaping["term"]), scale=weight * float(shaping.get("scale", 1.0)))
