"""The task's and the intent's action values at every stored step, the intent model replayed along the stored actions
as the fused actor runs it."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase, unravel_key
from tensordict.nn import TensorDictModuleBase

from torchrl_fusion.modules.keys import FusionKeys

__all__ = ["stored_action_values"]


@torch.no_grad()
def stored_action_values(
    episodes: TensorDictBase,
    task_module: TensorDictModuleBase,
    intent_module: TensorDictModuleBase,
    *,
    keys: FusionKeys | None = None,
    mask_key: str = "mask",
    is_init_key: str = "is_init",
    window: int | None = None,
    task_values: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """``Q`` and ``Q'`` for every candidate action along stored episodes, replaying the stored actions.

    The intent module runs in step mode, one time step for all episodes at once, with its carried state
    advanced by the action actually stored (its ``update_module()``, as the fused actor does), so ``Q'_t``
    sees the same history the intent model saw in training.

    Args:
        episodes (TensorDictBase): ``[K, T]`` padded episodes (:meth:`TrajectoryStorage.episodes`), each row one
            episode from its first step, with the observations the two modules read, the action and ``mask_key``.
        task_module (TensorDictModuleBase): writes ``keys.action_value`` (e.g. a ``QValueActor``'s ``module[0]``).
        intent_module (TensorDictModuleBase): writes ``keys.intent_action_value``; its ``update_module()``, if
            any, advances its state.

    Keyword Args:
        window (int, optional): restart the intent model's state every ``window`` steps, as
            :class:`~torchrl_fusion.transforms.IntentWindow` does at run time. Defaults to ``None`` (whole episodes).
        task_values (torch.Tensor, optional): ``q_task`` of an earlier call on the same episodes and task module
            (e.g. to replay another intent module): the task module is not run again.

    Returns:
        ``(q_task, q_intent, legal, valid)``: ``[K, T, n]``, ``[K, T, n]``, the legal-action mask ``[K, T, n]``
        (all legal without a stored ``keys.action_mask``) and the valid-step mask ``[K, T]``.
    """
    keys = keys if keys is not None else FusionKeys()
    if episodes.ndim != 2:
        raise ValueError(
            f"episodes must be a [K, T] tensordict of padded episodes, got batch size {tuple(episodes.batch_size)}."
        )
    valid = episodes.get(mask_key, None)
    if valid is None:
        valid = torch.ones(episodes.batch_size, dtype=torch.bool)
    valid = valid.reshape(episodes.batch_size).bool()
    if window is not None and (isinstance(window, bool) or not isinstance(window, int) or window < 1):
        raise ValueError(f"window must be a whole number of steps >= 1 or None, got {window!r}.")
    update = intent_module.update_module() if hasattr(intent_module, "update_module") else None
    carried = [key[1:] if len(key) > 2 else key[1] for key in (update.out_keys if update is not None else [])]
    state = {}
    q_task, q_intent = [], []
    horizon = episodes.shape[1]
    for t in range(horizon):
        step = episodes[:, t].exclude("next", mask_key).clone(False)
        restart = t == 0 if window is None else t % window == 0
        step.set(is_init_key, torch.full((episodes.shape[0], 1), restart, dtype=torch.bool))
        for key, value in state.items():
            step.set(key, value)
        if task_values is None:
            task_module(step)
            q_task.append(step.get(keys.action_value))
        else:  # written as the task module would, for an intent module that reads it
            step.set(keys.action_value, task_values[:, t])
        intent_module(step)
        if update is not None:
            update(step)
            state = {key: step.get(unravel_key(("next", key))) for key in carried}
        q_intent.append(step.get(keys.intent_action_value))
    q_task = torch.stack(q_task, 1).float() if task_values is None else task_values
    q_intent = torch.stack(q_intent, 1).float()
    if q_task.shape != q_intent.shape:
        raise ValueError(
            f"the task module writes {tuple(q_task.shape[2:])} action values per step but the intent module "
            f"{tuple(q_intent.shape[2:])}; both need one value per action."
        )
    legal = episodes.get(keys.action_mask, None) if keys.action_mask is not None else None
    legal = torch.ones_like(q_task, dtype=torch.bool) if legal is None else legal.reshape(q_task.shape).bool()
    return q_task, q_intent, legal, valid
