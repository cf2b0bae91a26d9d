"""What a policy's episodes would return, estimated from stored transitions alone: fitted Q evaluation.

The first-order estimate (:func:`~torchrl_fusion.calibration.predict_greedy_fusion`) scores the fused action on the
stored states only; it cannot see a policy walk into a loop the stored (ε-greedy task) episodes never made. Fitted
Q evaluation learns ``Q^π`` of the policy itself on the stored transitions — ``Q(s, a) ← r + γ Σ_a' π(a'|s') Q(s', a')``
— so a setting whose fused actions lead back where they came from loses its value through the bootstrap, wherever
the stored transitions cover the loop. The value network starts as a copy of the task's Q-network (the DQN's
estimate of its own greedy policy), and the fused and the task's greedy policy are evaluated the same way, so the
estimator's bias largely cancels in their ratio.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.objectives import HardUpdate

from torchrl_fusion.calibration.least_squares import least_squares_policy_value
from torchrl_fusion.calibration.transitions import _reward_and_ends, _transitions, greedy_probabilities
from torchrl_fusion.evaluation.retention import retention
from torchrl_fusion.objectives.fitted_q import FittedQEvaluationLoss

__all__ = ["PolicyValueEstimate", "fitted_policy_value", "predict_retention"]


@torch.no_grad()
def _start_values(network: TensorDictModuleBase, episodes: TensorDictBase, policy: torch.Tensor) -> torch.Tensor:
    first = episodes[:, 0].select(*network.in_keys).clone(False)
    network(first)
    values = first.get("action_value")
    start = policy[:, 0].to(values.dtype)
    return torch.where(start > 0, start * values, 0.0).sum(-1)


def fitted_policy_value(
    episodes: TensorDictBase,
    value_network: TensorDictModuleBase,
    policy: torch.Tensor,
    actions: torch.Tensor,
    valid: torch.Tensor,
    *,
    gamma: float,
    reward: torch.Tensor | None = None,
    bootstrap_truncated: bool = False,
    updates: int = 3000,
    batch_size: int = 256,
    lr: float = 1e-3,
    target_update_interval: int = 25,
    seed: int = 0,
) -> tuple[torch.Tensor, TensorDictModuleBase]:
    """Fitted Q evaluation of ``policy`` on stored episodes; returns ``V^π`` at each episode's first state.

    Args:
        episodes (TensorDictBase): ``[K, T]`` padded stored episodes with the value network's observation keys at
            the step and under ``"next"``, and ``("next", "reward")`` and ``("next", "terminated")`` (the stored
            task reward and whether the episode ended on the task's terms).
        value_network (TensorDictModuleBase): writes ``"action_value"``; a deep copy is trained, the argument is left
            untouched (start from the task's Q-network: its estimate of the greedy policy).
        policy (torch.Tensor): ``π(a | s_t)`` ``[K, T, n]`` at every stored step (e.g. the fused policy replayed by
            :func:`~torchrl_fusion.calibration.replay_fused_log_prob`, or :func:`greedy_probabilities` of it).
        actions (torch.Tensor): the stored action indices ``[K, T]``.
        valid (torch.Tensor): ``[K, T]``, the stored (unpadded) steps.

    Keyword Args:
        gamma (float): the discount (the task's).
        reward (torch.Tensor, optional): ``[K, T]`` per-step rewards to evaluate instead of the stored task reward
            (e.g. the intent model's redistributed reward ``r'``).
        bootstrap_truncated (bool, optional): whether an episode cut by its time limit continues past its last step.
            Defaults to ``False``: evaluation episodes end at the same limit, so what they count ends there too.
        updates, batch_size, lr, target_update_interval: the optimisation (Adam; a hard target update every
            ``target_update_interval`` updates, so ``updates / target_update_interval`` Bellman backups: 120 by
            default, enough to carry a reward back over the grid's 20-step horizon. With 1500 updates and a target
            update every 100 — 15 backups — every estimate stayed near the DQN's own, 0.7–0.99 of it, trapped
            settings included. Chosen on 4 of the 18 ``results/grid_sensitivity`` settings).
        seed (int, optional): seeds the sampling; the caller's global RNG is left as it was. Defaults to 0.

    Returns:
        ``(start_values, network)``: ``V^π(s_0)`` ``[K]`` per stored episode and the trained value network.
    """
    reward, terminated = _reward_and_ends(episodes, policy, valid, reward, bootstrap_truncated)
    network = copy.deepcopy(value_network)
    data = _transitions(episodes, list(network.in_keys), policy, actions, valid, reward, terminated)
    replay = TensorDictReplayBuffer(storage=LazyTensorStorage(data.numel()))  # _fit_policy_value sizes each draw
    replay.extend(data)
    loss = FittedQEvaluationLoss(network, gamma=gamma)
    _fit_policy_value(
        loss,
        replay,
        batch_size=min(batch_size, data.numel()),
        updates=updates,
        lr=lr,
        target_update_interval=target_update_interval,
        seed=seed,
    )
    return _start_values(network, episodes, policy), network


def _fit_policy_value(
    loss: FittedQEvaluationLoss,
    replay: TensorDictReplayBuffer,
    *,
    batch_size: int,
    updates: int,
    lr: float,
    target_update_interval: int,
    seed: int,
) -> None:
    """``updates`` Adam steps of ``loss`` on ``batch_size`` transitions of ``replay``, a hard target update every
    ``target_update_interval``; the caller's RNG is left as it was."""
    if (
        int(updates) != updates
        or updates < 1
        or int(target_update_interval) != target_update_interval
        or target_update_interval < 1
    ):
        raise ValueError(
            f"updates and target_update_interval must be integers >= 1, got {updates!r} and {target_update_interval!r}."
        )
    target = HardUpdate(loss, value_network_update_interval=int(target_update_interval))
    optimizer = torch.optim.Adam(loss.parameters(), lr=lr)
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        done = 0
        while done < updates:
            # One draw (with replacement) per target period, split into its batches: the buffer's per-call cost
            # was a third of an update's for the small networks of fitted_policy_values.
            period = min(int(target_update_interval), int(updates) - done)
            for batch in replay.sample(batch_size * period).split(batch_size):
                value = loss(batch)["loss_value"]
                optimizer.zero_grad()
                value.backward()
                optimizer.step()
                target.step()
            done += period


@dataclass(frozen=True)
class PolicyValueEstimate:
    """Fitted-Q estimates of two policies' returns from the same stored episodes' first states.

    Attributes:
        candidate (torch.Tensor): ``V`` of the evaluated policy (e.g. the fused one) per episode, ``[K]``, or
            ``[M, K]`` for ``M`` independent fits (other initialisations and batches).
        reference (torch.Tensor): ``V`` of the reference (the task's greedy policy), the same shape.
    """

    candidate: torch.Tensor
    reference: torch.Tensor

    def __post_init__(self) -> None:
        if self.candidate.shape != self.reference.shape or self.candidate.ndim not in (1, 2):
            raise ValueError(
                f"candidate and reference must both be [K] or [M, K], got {tuple(self.candidate.shape)} and "
                f"{tuple(self.reference.shape)}."
            )

    def retention(self, floor: float | None = None) -> float | None:
        """:func:`~torchrl_fusion.evaluation.retention` of the two mean start values (over episodes and fits)."""
        return retention(float(self.candidate.mean()), float(self.reference.mean()), floor)

    def retention_interval(
        self, floor: float | None = None, *, draws: int = 1000, seed: int = 0
    ) -> tuple[float, float]:
        """A 95 % bootstrap interval of :meth:`retention`: the stored episodes resampled (in pairs) and, with several
        fits, the fits of each policy resampled too.

        It covers which start states were stored and, with ``M > 1`` fits, how the fit itself varies.
        """
        generator = torch.Generator().manual_seed(seed)
        candidate, reference = (v.reshape(-1, v.shape[-1]) for v in (self.candidate, self.reference))
        fits, k = candidate.shape
        rows = torch.randint(k, (draws, 1, k), generator=generator)
        picks = [torch.randint(fits, (draws, fits, 1), generator=generator) for _ in range(2)]
        candidate = candidate[picks[0], rows].mean((-2, -1))
        reference = reference[picks[1], rows].mean((-2, -1))
        values = [retention(float(c), float(r), floor) for c, r in zip(candidate, reference)]
        values = torch.tensor([v for v in values if v is not None], dtype=torch.float64)
        if values.numel() == 0:
            return float("nan"), float("nan")
        return float(torch.quantile(values, 0.025)), float(torch.quantile(values, 0.975))


def predict_retention(
    episodes: TensorDictBase,
    task_module: TensorDictModuleBase,
    fused_log_prob: torch.Tensor,
    q_task: torch.Tensor,
    legal: torch.Tensor,
    actions: torch.Tensor,
    valid: torch.Tensor,
    *,
    gamma: float,
    greedy: bool = True,
    reference: torch.Tensor | None = None,
    method: str = "fitted",
    **fitting,
) -> PolicyValueEstimate:
    """The fused policy's and the task's greedy policy's returns, by :func:`fitted_policy_value` on the same data.

    Args:
        episodes, actions, valid: as :func:`fitted_policy_value`.
        task_module (TensorDictModuleBase): the task's Q-network module (writes ``"action_value"``); both
            evaluations start from a copy of it.
        fused_log_prob (torch.Tensor): ``log π_f`` ``[K, T, n]`` (:func:`~torchrl_fusion.calibration.replay_fused_log_prob`).
        q_task (torch.Tensor): the task's ``Q`` at the stored steps ``[K, T, n]``; its greedy policy is the reference.
        legal (torch.Tensor): ``[K, T, n]`` legal actions (true on padded steps).

    Keyword Args:
        gamma (float): the task's discount.
        greedy (bool, optional): evaluate the fused policy's greedy action (as the evaluation acts) rather than a
            sample of it. Defaults to ``True``.
        reference (torch.Tensor, optional): the reference's start values from an earlier call on the same episodes
            and task module (``estimate.reference``), to compare several settings without refitting it.
        method (str, optional): ``"fitted"`` (default: :func:`fitted_policy_value`, the whole network trained; about
            45 s per policy on the grid on a 2-core CPU) or ``"least_squares"`` (:func:`least_squares_policy_value` on
            the task network's fixed features; about 4 s). On ``results/grid_sensitivity`` only the fitted one told
            the settings that trap the agent (predicted 0.28–0.44) from those that succeed (0.56–0.88); the DQN's
            features, learned for ``Q*``, cannot represent the value of a policy that loops (0.62–0.86 against
            0.67–0.97). See ``results/prediction/``.
        **fitting: passed to the estimator (``ridge``, ``features`` for least squares; ``updates``, ``lr``, ``seed`` …
            for fitted).
    """
    if method not in ("least_squares", "fitted"):
        raise ValueError(f"method must be 'least_squares' or 'fitted', got {method!r}.")

    def value(policy):
        if method == "fitted":
            return fitted_policy_value(episodes, task_module, policy, actions, valid, gamma=gamma, **fitting)[0]
        return least_squares_policy_value(episodes, task_module, policy, actions, valid, gamma=gamma, **fitting)

    fused = greedy_probabilities(fused_log_prob, legal) if greedy else fused_log_prob.exp().nan_to_num(0.0)
    candidate = value(fused)
    if reference is None:
        reference = value(greedy_probabilities(q_task, legal))
    elif reference.shape != candidate.shape:
        raise ValueError(
            f"reference holds {tuple(reference.shape)} start values, the episodes {tuple(candidate.shape)}; pass the "
            f"reference of the same episodes."
        )
    return PolicyValueEstimate(candidate=candidate, reference=reference)
