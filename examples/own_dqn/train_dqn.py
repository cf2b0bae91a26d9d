"""A user's own DQN, trained outside torchrl_fusion with plain torchrl, and its episodes written as a Minari dataset
with Minari's own API — what a user brings to be personalised (docs/own_environment.md, "Bring your own policy and episodes").

Nothing here imports torchrl_fusion. Run from the repository root::

    python examples/own_dqn/train_dqn.py runs/own_dqn/user        # writes dqn.pt and minari/user/cartpole-dqn-v0

CartPole-v1 truncated at 200 steps; 20k frames of double DQN with ε annealed over 10k frames; every complete
episode the collector produced goes into the dataset (observation, action, reward, terminated, truncated).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from tensordict.nn import TensorDictSequential
from torch import nn
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs import GymEnv, SerialEnv
from torchrl.envs.utils import ExplorationType
from torchrl.modules import MLP, EGreedyModule, QValueActor
from torchrl.objectives import DQNLoss, HardUpdate

FRAMES, NUM_ENVS, MAX_STEPS, SEED = 20_000, 8, 200, 0


def make_env():
    return SerialEnv(
        NUM_ENVS, lambda: GymEnv("CartPole-v1", max_episode_steps=MAX_STEPS, categorical_action_encoding=True)
    )


def write_minari(episodes: list, dataset_id: str, root: Path) -> None:
    import minari
    from minari.data_collector import EpisodeBuffer

    buffers = []
    for i, ep in enumerate(episodes):
        observations = torch.cat([ep["observation"], ep["next", "observation"][-1:]]).numpy()
        buffers.append(
            EpisodeBuffer(
                id=i,
                observations=observations,
                actions=ep["action"].numpy(),
                rewards=ep["next", "reward"].reshape(-1).numpy(),
                terminations=ep["next", "terminated"].reshape(-1).numpy(),
                truncations=ep["next", "truncated"].reshape(-1).numpy(),
            )
        )
    os.environ["MINARI_DATASETS_PATH"] = str(root.resolve())
    minari.create_dataset_from_buffers(
        dataset_id,
        buffers,
        action_space=gym.spaces.Discrete(2),
        observation_space=gym.spaces.Box(-np.inf, np.inf, (4,), np.float32),
        algorithm_name="double DQN (plain torchrl)",
        author="a torchrl_fusion example",
        data_format="hdf5",
    )


def main(out: str) -> None:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(SEED)
    env = make_env()
    env.set_seed(SEED)
    actor = QValueActor(
        MLP(in_features=4, out_features=2, num_cells=[128, 128], activation_class=nn.ReLU),
        in_keys=["observation"],
        spec=env.action_spec[0],
    )
    explore = EGreedyModule(actor.spec, eps_init=1.0, eps_end=0.05, annealing_num_steps=FRAMES // 2)
    collector = Collector(
        env,
        TensorDictSequential(actor, explore),
        frames_per_batch=400,
        total_frames=FRAMES,
        exploration_type=ExplorationType.RANDOM,
        trajs_per_batch=NUM_ENVS,  # complete episodes only, one after another
        traj_format="cat",
    )
    buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(FRAMES + 1000), batch_size=128)
    loss = DQNLoss(actor, action_space=actor.spec, delay_value=True, double_dqn=True)
    loss.make_value_estimator(gamma=0.99)
    target = HardUpdate(loss, value_network_update_interval=200)
    optimizer = torch.optim.Adam(loss.parameters(), lr=1e-3)
    episodes, frames = [], 0
    for data in collector:
        data = data.exclude("collector")
        ends = data["next", "done"].reshape(-1).nonzero().squeeze(-1).tolist()
        start = 0
        for end in ends:
            episodes.append(data[start : end + 1].clone())
            start = end + 1
        buffer.extend(data)
        frames += data.numel()
        explore.step(data.numel())
        if len(buffer) >= 1000:
            for _ in range(data.numel() // 4):
                value = loss(buffer.sample())["loss"]
                optimizer.zero_grad()
                value.backward()
                nn.utils.clip_grad_norm_(loss.parameters(), 10.0)
                optimizer.step()
                target.step()
        returns = [float(e["next", "reward"].sum()) for e in episodes[-NUM_ENVS:]]
        print(f"frames {frames}: ε {explore.eps.item():.2f}, last episodes' return {np.mean(returns):.1f}", flush=True)
    collector.shutdown()
    torch.save(actor.state_dict(), out / "dqn.pt")
    write_minari(episodes, "user/cartpole-dqn-v0", out / "minari")
    print(
        f"wrote {out / 'dqn.pt'} and {len(episodes)} episodes to the Minari dataset user/cartpole-dqn-v0 in {out / 'minari'}"
    )


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "runs/own_dqn/user")
