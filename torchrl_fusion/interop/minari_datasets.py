"""Minari datasets in and out (``minari``, the optional extra ``torchrl_fusion[minari]``), read and written with
Minari's own API from a local datasets directory: nothing is downloaded.

torchrl's ``MinariExperienceReplay(load_from_local_minari=True)`` reads the same files, but in torchrl 0.14.1 it
returned all-zero steps for a local dataset (its ``memmap_like`` copy keeps the structure, not the values), so the
episodes are read here through ``minari.load_dataset``.
"""

from __future__ import annotations

import contextlib
import os
import warnings
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDict

from torchrl_fusion.data import TrajectoryStorage
from torchrl_fusion.envs.registration import EnvRegistration
from torchrl_fusion.interop.episodes import SCORE_KEY, step_layout

__all__ = ["read_minari", "export_minari"]


def _minari():
    try:
        import minari
    except ImportError:
        raise ImportError(
            "Minari datasets need the optional extra: pip install 'torchrl_fusion[minari]' (minari with h5py)."
        ) from None
    return minari


@contextlib.contextmanager
def _datasets_root(root: str | os.PathLike | None):
    """Minari finds datasets under ``$MINARI_DATASETS_PATH``: point it at ``root`` for the duration."""
    if root is None:
        yield
        return
    previous = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(Path(root).resolve())
    try:
        yield
    finally:
        if previous is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = previous


def _tensor(value, what: str, source: str) -> torch.Tensor:
    array = np.asarray(value)
    if array.dtype == object:
        raise ValueError(f"{source}: {what} is not a numeric array (dtype object); only arrays are imported.")
    return torch.from_numpy(np.ascontiguousarray(array))


def _states(episode_steps: int, value, key, out: dict, source: str) -> None:
    """An entry of every state ``s_0 .. s_T`` (``T + 1`` values) as the step's and the next step's entry."""
    tensor = _tensor(value, f"{key!r}", source)
    if tensor.shape[0] == episode_steps + 1:
        out.setdefault(key, []).append(tensor[:-1])
        out.setdefault(("next", key), []).append(tensor[1:])
    elif tensor.shape[0] == episode_steps:  # an info written after each step only: the next state's
        out.setdefault(("next", key), []).append(tensor)
    else:
        raise ValueError(f"{source}: {key!r} has {tensor.shape[0]} values for an episode of {episode_steps} steps.")


def read_minari(dataset_id: str, root: str | os.PathLike | None = None, *, observation_key: str = "observation"):
    """The episodes of a local Minari dataset as flat torchrl steps (``"next"`` holding the next state, the reward
    and the done flags), ready for :func:`~torchrl_fusion.interop.import_episodes`.

    The observation (an array) becomes ``observation_key``; a dict observation keeps its keys. Every info given for
    every state (``T + 1`` values) becomes an entry of the step and of ``"next"`` (the wish's signals travel so), an
    info given after each step only (``T`` values) an entry of ``"next"``; ``infos["score"]`` is the episode's score.

    Args:
        dataset_id (str): the dataset's id (``"namespace/name-v0"``).
        root (path, optional): the Minari datasets directory; defaults to Minari's (``$MINARI_DATASETS_PATH`` or
            ``~/.minari/datasets``). Never downloads.
        observation_key (str, optional): the entry an array observation goes to. Defaults to ``"observation"``.
    """
    minari = _minari()
    source = f"the Minari dataset {dataset_id!r}" + (f" in {root}" if root is not None else "")
    with _datasets_root(root):
        try:
            dataset = minari.load_dataset(dataset_id, download=False)
        except FileNotFoundError:
            where = root if root is not None else os.environ.get("MINARI_DATASETS_PATH", "~/.minari/datasets")
            raise FileNotFoundError(
                f"{source} is not there: no {Path(where) / dataset_id} (local datasets only; nothing is downloaded)."
            ) from None
        except ValueError as err:
            raise ValueError(f"{source} cannot be opened: {err}") from None
    columns: dict = {}
    for episode in dataset.iterate_episodes():
        steps = len(episode.rewards)
        observations = episode.observations
        if isinstance(observations, dict):
            for key, value in observations.items():
                _states(steps, value, key, columns, source)
        else:
            _states(steps, observations, observation_key, columns, source)
        columns.setdefault("action", []).append(_tensor(episode.actions, "actions", source))
        columns.setdefault(("next", "reward"), []).append(_tensor(episode.rewards, "rewards", source).reshape(-1, 1))
        terminated = _tensor(episode.terminations, "terminations", source).bool().reshape(-1, 1)
        truncated = _tensor(episode.truncations, "truncations", source).bool().reshape(-1, 1)
        if steps and not bool(terminated[-1] | truncated[-1]):
            raise ValueError(
                f"{source}: episode {episode.id} does not end (its last step is neither terminated nor truncated)."
            )
        columns.setdefault(("next", "terminated"), []).append(terminated)
        columns.setdefault(("next", "truncated"), []).append(truncated)
        columns.setdefault(("next", "done"), []).append(terminated | truncated)
        for key, value in (episode.infos or {}).items():
            if isinstance(value, dict):
                continue  # nested infos: not signals of a step
            if key == SCORE_KEY:
                score = _tensor(value, "infos['score']", source).reshape(-1).double()
                columns.setdefault(SCORE_KEY, []).append(score[:1].expand(steps).clone() if steps else score[:0])
                if not bool((score == score[0]).all()):
                    raise ValueError(f"{source}: infos['score'] changes within episode {episode.id}.")
            else:
                _states(steps, value, key, columns, source)
    if not columns:
        raise ValueError(f"{source} holds no episodes.")
    lengths = {key: sum(v.shape[0] for v in values) for key, values in columns.items()}
    total = lengths["action"]
    uneven = sorted(str(k) for k, n in lengths.items() if n != total)
    if uneven:
        raise ValueError(f"{source}: the entries {uneven[:5]} are not given for every step of every episode.")
    return TensorDict({key: torch.cat(values) for key, values in columns.items()}, batch_size=[total])


def _space(dtype: torch.dtype, shape):
    import gymnasium as gym

    numpy_dtype = torch.empty(0, dtype=dtype).numpy().dtype
    if dtype == torch.uint8:
        return gym.spaces.Box(0, 255, tuple(shape), numpy_dtype)
    if dtype.is_floating_point:
        return gym.spaces.Box(-np.inf, np.inf, tuple(shape), numpy_dtype)
    info = np.iinfo(numpy_dtype)
    return gym.spaces.Box(info.min, info.max, tuple(shape), numpy_dtype)


def export_minari(
    storage: TrajectoryStorage,
    registration: EnvRegistration,
    dataset_id: str,
    root: str | os.PathLike | None = None,
    *,
    score_name: str = "score",
    description: str | None = None,
):
    """Writes the stored episodes as a local Minari dataset (``data_format="hdf5"``) and returns it.

    The observation the networks read is the dataset's observation; every other observation entry of the env (the
    wish's signals, the action mask, …) is an info of every state, and the scores under ``score_name`` (when every
    episode has one) ``infos["score"]``: :func:`read_minari` then :func:`~torchrl_fusion.interop.import_episodes`
    give back the same episodes, steps and scores.

    Args:
        storage (TrajectoryStorage): the episodes.
        registration (EnvRegistration): their environment (for the spaces and the entries to keep).
        dataset_id (str): the new dataset's id (``"namespace/name-v0"``); it must not exist yet.
        root (path, optional): the Minari datasets directory (see :func:`read_minari`).
        score_name (str, optional): the score set to export. Defaults to ``"score"``.
        description (str, optional): the dataset's description.
    """
    minari = _minari()
    import gymnasium as gym
    from minari.data_collector import EpisodeBuffer

    if not len(storage):
        raise ValueError("the trajectory storage holds no episodes to export.")
    layout = step_layout(registration)
    obs_key = registration.observation_key
    if not isinstance(obs_key, str):
        raise ValueError(f"a Minari observation must be a top-level entry, not {obs_key!r}.")
    try:
        scores = storage.scores(score_name)
    except KeyError:
        scores = {}
    scored = len(scores) == len(storage)
    buffers = []
    for episode_id in storage.episode_ids.tolist():
        steps = storage.episodes([episode_id])[0]
        steps = steps[steps.get("mask")]
        n = steps.shape[0]

        def states(key):
            return torch.cat([steps.get(key), steps.get(("next", key))[-1:]]).numpy()

        infos = {key: states(key) for key in layout.observations if key != obs_key and isinstance(key, str)}
        if scored:
            infos[SCORE_KEY] = np.full(n + 1, scores[episode_id], dtype=np.float64)
        action = steps.get("action")
        action = action.argmax(-1) if layout.encoding == "one_hot" else action.reshape(n)
        buffers.append(
            EpisodeBuffer(
                id=episode_id,
                observations=states(obs_key),
                actions=action.numpy(),
                rewards=steps.get(("next", "reward")).reshape(n).double().numpy(),
                terminations=steps.get(("next", "terminated")).reshape(n).numpy(),
                truncations=steps.get(("next", "truncated")).reshape(n).numpy(),
                infos=infos,
            )
        )
    dtype, shape = layout.observations[obs_key]
    with _datasets_root(root), warnings.catch_warnings():
        # Minari warns for every optional metadata field left empty (author, permalink, eval env, env spec).
        warnings.filterwarnings("ignore", category=UserWarning, module=r"minari\.")
        return minari.create_dataset_from_buffers(
            dataset_id,
            buffers,
            action_space=gym.spaces.Discrete(layout.num_actions),
            observation_space=_space(dtype, shape),
            algorithm_name="torchrl_fusion task stage (DQN, ε-greedy)",
            description=description
            or f"Episodes of {registration.name!r} stored by torchrl_fusion; infos hold the env's other per-state "
            f"entries{' and the episode score' if scored else ''}.",
            data_format="hdf5",
        )
