"""Episodes from elsewhere in the layout an environment's registration stores: what every importer goes through."""

from __future__ import annotations

import os
import shutil
from dataclasses import dataclass
from pathlib import Path

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.utils import NestedKey, unravel_key
from torchrl.envs import TransformedEnv

from torchrl_fusion.data import TrajectoryStorage
from torchrl_fusion.envs.registration import EnvRegistration

__all__ = ["StepLayout", "step_layout", "to_stored_steps", "import_episodes", "SCORE_KEY"]

SCORE_KEY = "score"
"""The per-step entry that carries an episode's score through formats without episode-level fields (constant within
an episode): a replay buffer's ``"score"``, a Minari dataset's ``infos["score"]``."""

_DONE_KEYS = ("done", "terminated", "truncated")


@dataclass(frozen=True)
class StepLayout:
    """The entries one stored step has for an environment, as its own task stage would store them.

    Attributes:
        observations: every observation entry (the networks' observation, the wish's signals, the action mask, …)
            ``→ (dtype, shape)``, present at the step and under ``"next"``.
        action: ``(dtype, shape)`` of the action in the env's encoding.
        encoding: ``"categorical"`` or ``"one_hot"``.
        num_actions: the number of discrete actions.
    """

    observations: dict[NestedKey, tuple[torch.dtype, torch.Size]]
    action: tuple[torch.dtype, torch.Size]
    encoding: str
    num_actions: int


def step_layout(registration: EnvRegistration) -> StepLayout:
    """The :class:`StepLayout` of ``registration``'s env, read from its specs (one env, never stepped)."""
    registration.probe()
    env = registration.make_env(1, 0)
    try:
        batch = len(env.batch_size)
        observations = {
            key: (spec.dtype, spec.shape[batch:]) for key, spec in env.full_observation_spec.items(True, True)
        }
        action = env.full_action_spec[env.action_keys[0]]
        action_layout = (action.dtype, action.shape[batch:])
        return StepLayout(observations, action_layout, registration.action_space, registration.num_actions)
    finally:
        env.close(raise_if_closed=False)


def _name(key: NestedKey) -> str:
    return "/".join((key,) if isinstance(key, str) else key)


def _recompute_from_observations(registration: EnvRegistration, steps: TensorDictBase, missing: list) -> TensorDict:
    """The ``missing`` observation entries computed by the registration env's transforms from what ``steps`` hold
    (e.g. a signal a ``Transform`` derives from the observation), at the step and under ``"next"``."""
    env = registration.make_env(1, 0)
    try:
        transform = env.transform if isinstance(env, TransformedEnv) else None
        computed = TensorDict(batch_size=steps.batch_size)
        if transform is None:
            return computed
        for prefix in ((), ("next",)):
            source = steps.get(prefix) if prefix else steps.exclude("next")
            try:
                # _call is what the env applies to every step's output; forward (for replay buffers) only runs
                # transforms that define _apply_transform.
                out = transform._call(source.clone())
            except Exception as err:  # a transform that needs the simulator (or its own state) cannot run offline
                raise ValueError(
                    f"the episodes lack {[_name(k) for k in missing]}, and {registration.name!r}'s env transforms "
                    f"cannot compute them from the stored observations ({type(err).__name__}: {err}); add them to the "
                    f"episodes."
                ) from None
            for key in missing:
                if key in out.keys(True, True):
                    computed.set(unravel_key((*prefix, key)), out.get(key))
        return computed
    finally:
        env.close(raise_if_closed=False)


def _actions(action: torch.Tensor, layout: StepLayout, source: str) -> torch.Tensor:
    n = layout.num_actions
    if action.is_floating_point() and not torch.equal(action, action.round()):
        raise ValueError(f"{source}: the actions are {action.dtype} values, not discrete ones ({n} actions expected).")
    one_hot_given = action.ndim == 2 and action.shape[-1] == n and bool(((action == 0) | (action == 1)).all())
    if one_hot_given and bool((action.sum(-1) == 1).all()):
        index = action.argmax(-1)
    elif action.ndim == 1 or (action.ndim == 2 and action.shape[-1] == 1):
        index = action.reshape(-1).long()
    else:
        raise ValueError(
            f"{source}: actions of shape {tuple(action.shape[1:])} do not fit the env's action space (a discrete "
            f"choice among {n}: an index, or a one-hot vector of {n})."
        )
    if index.numel() and (int(index.min()) < 0 or int(index.max()) >= n):
        raise ValueError(
            f"{source}: actions range over {int(index.min())}..{int(index.max())}, but the env has {n} actions "
            f"(0..{n - 1}): these episodes come from another action space."
        )
    if layout.encoding == "one_hot":
        return torch.nn.functional.one_hot(index, n).to(layout.action[0])
    return index.to(layout.action[0]).reshape(-1, *layout.action[1])


def _cast(value: torch.Tensor, dtype: torch.dtype, shape: torch.Size, what: str, source: str) -> torch.Tensor:
    if tuple(value.shape[1:]) != tuple(shape):
        squeezed = lambda dims: [d for d in dims if d != 1]  # noqa: E731
        if squeezed(value.shape[1:]) == squeezed(shape):  # a flat per-step signal for a [1]-shaped spec, and back
            value = value.reshape(value.shape[0], *shape)
        else:
            raise ValueError(
                f"{source}: {what!r} has shape {tuple(value.shape[1:])} per step, the env's spec {tuple(shape)}."
            )
    if dtype == torch.bool and value.dtype != torch.bool:
        if not bool(((value == 0) | (value == 1)).all()):
            raise ValueError(f"{source}: {what!r} must be boolean (0 or 1), got other values.")
    return value.to(dtype)


def to_stored_steps(steps: TensorDictBase, registration: EnvRegistration, *, source: str = "the episodes") -> tuple:
    """Flat steps of complete episodes (in order, each closed by a done flag) in ``registration``'s layout.

    Every observation entry of the env's specs is taken from ``steps`` (cast to the spec's dtype, one-hot and index
    actions converted to the env's encoding); entries ``steps`` lacks are computed by the env's transforms from the
    observations (a signal a ``Transform`` derives), else the error names them. Done flags: ``("next", "done")``, or
    ``terminated | truncated``; a missing ``terminated`` is ``done``, a missing ``truncated`` is ``done & ~terminated``.
    Steps after the last done flag (an episode still running when the data was saved) are left out.

    Args:
        steps (TensorDictBase): ``[N]`` steps in torchrl's layout (``"next"`` holding the next observation,
            ``"reward"`` and the done flags). Other entries are ignored, but ``"score"`` (see :data:`SCORE_KEY`).
        registration (EnvRegistration): the environment the episodes come from.
        source (str, optional): how errors name the data (a path, a dataset id).

    Returns:
        ``(stored, scores, dropped)``: the ``[M]`` steps, one score per episode (``None`` when ``steps`` has no
        ``"score"``), and the number of trailing steps left out.
    """
    if steps.ndim != 1:
        raise ValueError(f"{source}: expected flat [N] steps, got batch size {tuple(steps.batch_size)}.")
    layout = step_layout(registration)
    keys = set(steps.keys(True, True))
    obs_key = registration.observation_key
    required = ["action", ("next", "reward"), obs_key, unravel_key(("next", obs_key))]
    absent = [_name(k) for k in required if k not in keys]
    if not any(("next", k) in keys for k in _DONE_KEYS[:2]):
        absent.append("next/done (or next/terminated)")
    if absent:
        raise ValueError(
            f"{source} lacks {absent}; it has {sorted(_name(k) for k in keys)[:20]}. Episodes need the env's "
            f"observation {_name(obs_key)!r} before and after each step, the action, and the reward and done flag."
        )
    nxt = steps.get("next")
    done = nxt.get("done", None)
    terminated = nxt.get("terminated", None)
    truncated = nxt.get("truncated", None)
    done = (terminated.bool() | (truncated.bool() if truncated is not None else False)) if done is None else done.bool()
    done = done.reshape(-1)
    terminated = done if terminated is None else terminated.bool().reshape(-1)
    truncated = (done & ~terminated) if truncated is None else truncated.bool().reshape(-1)
    if not done.any():
        raise ValueError(f"{source}: no step ends an episode (no done flag is set): there is no complete episode.")
    end = int(done.nonzero().max()) + 1
    dropped = steps.shape[0] - end
    steps, done, terminated, truncated = steps[:end], done[:end], terminated[:end], truncated[:end]

    stored = TensorDict(batch_size=[end])
    stored.set("action", _actions(steps.get("action"), layout, source))
    reward = steps.get(("next", "reward")).reshape(end, -1)
    if reward.shape[-1] != 1:
        raise ValueError(f"{source}: {reward.shape[-1]} rewards per step; the task policy's reward is one number.")
    stored.set(("next", "reward"), reward.float())
    flags = {"done": done, "terminated": terminated, "truncated": truncated}
    for name, value in flags.items():
        stored.set(("next", name), value.reshape(end, 1))
        stored.set(name, torch.zeros(end, 1, dtype=torch.bool))  # within an episode no step starts done
    missing = [k for k in layout.observations if k not in keys or unravel_key(("next", k)) not in keys]
    computed = _recompute_from_observations(registration, steps, missing) if missing else TensorDict(batch_size=[end])
    available = keys | set(computed.keys(True, True))
    for key, (dtype, shape) in layout.observations.items():
        for where in (key, unravel_key(("next", key))):
            if where not in available:
                raise ValueError(
                    f"{source} lacks {_name(where)!r}, which {registration.name!r}'s env writes every step, and its "
                    f"transforms do not compute it from the observation; add it to the episodes (a Minari dataset: "
                    f"as infos[{_name(key)!r}] of every state)."
                )
            value = steps.get(where) if where in keys else computed.get(where)
            stored.set(where, _cast(value, dtype, shape, _name(where), source))
    scores = None
    if SCORE_KEY in keys:
        per_step = steps.get(SCORE_KEY).reshape(end, -1)[:, 0].double()
        starts = torch.cat([torch.zeros(1, dtype=torch.long), done.nonzero().squeeze(-1)[:-1] + 1])
        episode = torch.cumsum(done.long(), 0) - done.long()
        scores = per_step[starts]
        if not torch.equal(per_step, scores[episode]):
            raise ValueError(f"{source}: {SCORE_KEY!r} changes within an episode; it must be one score per episode.")
        scores = scores.float()
    return stored, scores, dropped


def import_episodes(
    steps: TensorDictBase,
    registration: EnvRegistration,
    path: str | os.PathLike | None = None,
    *,
    source: str = "the episodes",
    score_name: str = "score",
) -> TrajectoryStorage:
    """Complete episodes from ``steps`` (see :func:`to_stored_steps`) in a new :class:`TrajectoryStorage`.

    With a ``path`` the storage is written beside it first and renamed into place once complete, so a killed import
    leaves nothing at ``path``; ``path`` must not hold a storage yet. Scores that came with the episodes are kept
    under ``score_name``.

    Examples:
        >>> from torchrl_fusion.testing import LineWorldEnv
        >>> registration = EnvRegistration("line", lambda num_envs, seed: LineWorldEnv(batch_size=[num_envs]))
        >>> steps = LineWorldEnv().rollout(50, break_when_any_done=False)
        >>> steps = steps[: int(steps["next", "done"].nonzero()[-1, 0]) + 1]  # whole episodes
        >>> storage = import_episodes(steps, registration)
        >>> storage.num_steps == steps.shape[0], len(storage) == int(steps["next", "done"].sum())
        (True, True)
    """
    stored, scores, dropped = to_stored_steps(steps, registration, source=source)
    if dropped:
        print(f"[import] {source}: left out the last {dropped} steps (an episode without its end).")
    if path is None:
        storage = TrajectoryStorage(stored.shape[0])
        storage.extend(stored)
    else:
        path = Path(path)
        if (path / "trajectories.json").exists():
            raise FileExistsError(f"{path} already holds a trajectory storage; import into another directory.")
        staged = path.with_name(f".{path.name}.importing")
        shutil.rmtree(staged, ignore_errors=True)
        staged.parent.mkdir(parents=True, exist_ok=True)
        storage = TrajectoryStorage(stored.shape[0], staged)
        storage.extend(stored)
        if scores is not None:
            storage.set_scores(storage.episode_ids, scores, score_name)
        shutil.rmtree(path, ignore_errors=True)  # an empty directory (or the leftovers of nothing committed)
        os.rename(staged, path)
        return TrajectoryStorage.load(path)
    if scores is not None:
        storage.set_scores(storage.episode_ids, scores, score_name)
    return storage
