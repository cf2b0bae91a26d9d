"""The fused actor: task Q-network + intent model + Boltzmann policies + a fusion operator."""

from __future__ import annotations

import dataclasses
import math

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase, TensorDictSequential
from torchrl.data import TensorSpec
from torchrl.envs.utils import ExplorationType, exploration_type

from torchrl_fusion._checks import (
    check_action_mask,
    check_finite_tensor,
    check_positive_float,
    check_temperature_tensor,
)
from torchrl_fusion.modules.actions import action_space_name, index_to_action
from torchrl_fusion.modules.fusion import FusionOperator, make_fusion_operator
from torchrl_fusion.modules.keys import FusionKeys, set_derived
from torchrl_fusion.modules.policies import _as_row_temperature, boltzmann_log_prob, scalar_like
from torchrl_fusion.modules.task_budget import TaskAdvantageBudget

__all__ = ["PolicyFusion", "FusedActor"]


class PolicyFusion(TensorDictModuleBase):
    """Turns task and intent action values into Boltzmann policies, fuses them and picks an action.

    Reads ``Q`` and ``Q'`` (one value per candidate action), the optional action mask and, for dynamic
    fusion, ``T_ψ`` from the tensordict (carried by :class:`~torchrl_fusion.transforms.DynamicTemperature`).
    Writes the action, the three log-policies and the candidate redistributed rewards
    ``r_t(a) = Q'_t(a) − Q'_{t−1}(a_{t−1})`` (Eq. 1), where ``Q'_{t−1}(a_{t−1})`` is the carried
    ``last_intent_value`` entry (0 when absent, i.e. at an episode start or without the transform).

    The action is ``argmax`` of the fused policy over legal actions (the paper's greedy evaluation)
    unless the exploration type is ``ExplorationType.RANDOM``, in which case it is sampled from the
    fused policy. Note that torchrl collectors default to ``RANDOM``: pass
    ``exploration_type=ExplorationType.DETERMINISTIC`` to evaluate greedily.

    Args:
        task_temperature (float): ``T_φ > 0``.

    Keyword Args:
        intent_temperature (float, optional): a fixed ``T_ψ`` (static fusion). ``None`` (default) reads
            ``T_ψ`` per row from ``keys.intent_temperature`` (dynamic fusion).
        fusion (str or FusionOperator, optional): a registered operator name (see
            :data:`~torchrl_fusion.modules.FUSION_OPERATORS`) or an operator. Defaults to ``"geometric"``
            (Eq. 5). ``"task"`` and ``"intent"`` give the DQN and RUDDER baselines.
        fusion_kwargs (dict, optional): keyword arguments of the operator, when given by name.
        action_space (str or TensorSpec, optional): ``"categorical"`` (an index, the default) or
            ``"one_hot"``; or the env's action spec, from which the encoding is read.
        keys (FusionKeys, optional): tensordict keys; defaults to :class:`FusionKeys`'s.
        validate (bool, optional): reject NaN/Inf values, mismatched action counts and empty masks with
            a ``ValueError``. Defaults to ``True``.
        default_interaction_type (ExplorationType, optional): used when no exploration type is set.
            Defaults to ``ExplorationType.DETERMINISTIC``.
    """

    def __init__(
        self,
        task_temperature: float,
        *,
        intent_temperature: float | None = None,
        fusion: str | FusionOperator = "geometric",
        fusion_kwargs: dict | None = None,
        action_space: str | TensorSpec = "categorical",
        keys: FusionKeys | None = None,
        validate: bool = True,
        default_interaction_type: ExplorationType = ExplorationType.DETERMINISTIC,
    ) -> None:
        super().__init__()
        self.keys = keys = keys if keys is not None else FusionKeys()
        self.task_temperature = check_positive_float(task_temperature, "task_temperature")
        self.intent_temperature = (
            None if intent_temperature is None else check_positive_float(intent_temperature, "intent_temperature")
        )
        self.fusion = make_fusion_operator(fusion, **(fusion_kwargs or {}))
        self.action_space = action_space_name(action_space)
        self.validate = validate
        self.default_interaction_type = default_interaction_type

        in_keys = [keys.action_value, keys.intent_action_value, keys.last_intent_value]
        if keys.action_mask is not None:
            in_keys.append(keys.action_mask)
        if self.intent_temperature is None:
            in_keys.append(keys.intent_temperature)
        self.in_keys = in_keys
        self.out_keys = [
            keys.action,
            keys.task_log_prob,
            keys.intent_log_prob,
            keys.fused_log_prob,
            keys.redistributed_reward,
        ]

    @property
    def is_dynamic(self) -> bool:
        """``True`` when ``T_ψ`` is read from the tensordict rather than fixed."""
        return self.intent_temperature is None

    def _intent_temperature(self, tensordict: TensorDictBase) -> float | torch.Tensor:
        if self.intent_temperature is not None:
            return self.intent_temperature
        temperature = tensordict.get(self.keys.intent_temperature, None)
        if temperature is None:
            raise KeyError(
                f"dynamic fusion reads T_ψ from {self.keys.intent_temperature!r}, which is not in the tensordict; "
                f"wrap the env with torchrl_fusion.transforms.DynamicTemperature, or pass intent_temperature=<float> "
                f"for static fusion."
            )
        return temperature

    def _checked_dtypes(self, q_task, q_intent, mask) -> None:
        """What Python sees without touching the values: a bool or complex dtype, a mask of the wrong dtype or width."""
        keys = self.keys
        for values, key, what in ((q_task, keys.action_value, "task"), (q_intent, keys.intent_action_value, "intent")):
            if values.dtype == torch.bool or values.is_complex():
                check_finite_tensor(values, f"{what} action values {key!r}")  # raises the TypeError naming the dtype
        if mask is not None and (mask.dtype != torch.bool or mask.shape[-1] != q_task.shape[-1]):
            check_action_mask(mask, q_task.shape[-1], f"action mask {keys.action_mask!r}")  # raises

    def _log_probs(self, q_task, q_intent, illegal, intent_temperature):
        """Both Boltzmann policies, with every check of the values in one reduction and one host synchronisation:
        the logits are finite only where the values and temperatures are (NaN and ±inf reach their sum), the log of
        a temperature is finite only where it is positive, and a row of the mask without a legal action leaves the
        row's log-probabilities NaN (their maximum carries it). ``None`` where that reduction fails — bad input, or
        finite values whose logits overflow: the caller then takes the checked path, which names the problem or
        handles the overflow. ``illegal`` is the mask's complement (computed once per step)."""
        temperature = _as_row_temperature(intent_temperature, q_intent, validate=False)
        per_row = isinstance(temperature, torch.Tensor)  # dynamic fusion; a float was checked when it was set
        task_logits = q_task / scalar_like(self.task_temperature, q_task)
        intent_logits = q_intent / (temperature if per_row else scalar_like(temperature, q_intent))
        # Before masking (a NaN behind the mask is bad input too); log T is NaN or -inf where T is not positive.
        both = task_logits + intent_logits
        total = (both + temperature.log() if per_row else both).sum()
        if illegal is not None:  # in place: both logits are fresh tensors of this step
            task_logits.masked_fill_(illegal, -math.inf)
            intent_logits.masked_fill_(illegal, -math.inf)
        task_log_prob = torch.log_softmax(task_logits, dim=-1)
        intent_log_prob = torch.log_softmax(intent_logits, dim=-1)
        if illegal is not None:
            total = total + task_log_prob.amax()  # NaN where a row holds no legal action
        if not math.isfinite(total.item()):  # one scalar read (torch.isfinite is four ops)
            return None
        return task_log_prob, intent_log_prob

    def _check_inputs(self, q_task, q_intent, mask, intent_temperature) -> None:
        """Names what failed :meth:`_log_probs`' reduction — NaN or Inf action values, a row of the mask without a legal
        action, a temperature that is not finite and positive — and returns where none did (the logits overflowed)."""
        keys = self.keys
        check_finite_tensor(q_task, f"task action values {keys.action_value!r}")
        check_finite_tensor(q_intent, f"intent action values {keys.intent_action_value!r}")
        if mask is not None:
            check_action_mask(mask, q_task.shape[-1], f"action mask {keys.action_mask!r}")
        if isinstance(intent_temperature, torch.Tensor):
            check_temperature_tensor(intent_temperature, "temperature")

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        keys = self.keys
        q_task = tensordict.get(keys.action_value)
        q_intent = tensordict.get(keys.intent_action_value)
        if q_task.shape != q_intent.shape:
            raise ValueError(
                f"task action values {keys.action_value!r} have shape {tuple(q_task.shape)} but intent action values "
                f"{keys.intent_action_value!r} have shape {tuple(q_intent.shape)}; both need one value per action."
            )
        mask = tensordict.get(keys.action_mask, None) if keys.action_mask is not None else None
        intent_temperature = self._intent_temperature(tensordict)
        if self.validate:
            self._checked_dtypes(q_task, q_intent, mask)
        illegal = None if mask is None else ~mask
        log_probs = self._log_probs(q_task, q_intent, illegal, intent_temperature)
        if log_probs is None:  # bad input (named here) or an overflow (handled by boltzmann_log_prob)
            if self.validate:
                self._check_inputs(q_task, q_intent, mask, intent_temperature)
            log_probs = (
                boltzmann_log_prob(q_task, self.task_temperature, mask, validate=False),
                boltzmann_log_prob(q_intent, intent_temperature, mask, validate=False),
            )
        task_log_prob, intent_log_prob = log_probs
        fused_log_prob = self.fusion(task_log_prob, intent_log_prob, mask, illegal=illegal, inputs_masked=True)

        interaction = exploration_type() or self.default_interaction_type
        if interaction == ExplorationType.RANDOM:
            flat = fused_log_prob.exp().reshape(-1, fused_log_prob.shape[-1])
            index = torch.multinomial(flat, 1).reshape(fused_log_prob.shape[:-1])
        else:
            index = fused_log_prob.argmax(-1)

        last_value = tensordict.get(keys.last_intent_value, None)
        redistributed_reward = q_intent if last_value is None else q_intent - last_value

        set_derived(tensordict, keys.action, index_to_action(index, self.action_space, q_task.shape[-1]))
        set_derived(tensordict, keys.task_log_prob, task_log_prob)
        set_derived(tensordict, keys.intent_log_prob, intent_log_prob)
        set_derived(tensordict, keys.fused_log_prob, fused_log_prob)
        set_derived(tensordict, keys.redistributed_reward, redistributed_reward)
        return tensordict

    def extra_repr(self) -> str:
        intent = "dynamic (from the tensordict)" if self.is_dynamic else self.intent_temperature
        return (
            f"fusion={self.fusion.name!r}, task_temperature={self.task_temperature}, "
            f"intent_temperature={intent}, action_space={self.action_space!r}"
        )


class FusedActor(TensorDictSequential):
    """Dynamic policy fusion as one actor (paper Algorithm 1).

    Runs, in order: the task Q-network (writes ``Q(s_t, ·)``), the intent model (writes
    ``Q'(s_t, ·)`` for every candidate action), :class:`PolicyFusion` (picks the action) and, if
    given, ``intent_update_module`` (e.g. a recurrent intent model advancing its state with the
    action actually taken). Together with the :class:`~torchrl_fusion.transforms.DynamicTemperature`
    transform on the environment, which carries ``g`` and ``T_ψ`` per sub-environment, this is the
    paper's dynamic fusion. The baselines are configurations of the same actor:

    ============================  ====================================================
    method                        configuration
    ============================  ====================================================
    dynamic fusion (the paper's)  ``intent_temperature=None`` + ``DynamicTemperature``
    static fusion                 ``intent_temperature=T`` (e.g. ``T_max / 2``)
    DQN (task only)               ``fusion="task"``
    RUDDER (intent only)          ``fusion="intent"``
    other fusion operators        ``fusion="product"``, ``"mixture"``, ...
    ============================  ====================================================

    Args:
        task_module (TensorDictModuleBase): writes the task action values ``keys.action_value``, e.g.
            the value network of a torchrl ``QValueActor`` (``actor.module[0]``).
        intent_module (TensorDictModuleBase): writes ``keys.intent_action_value``, one value per action.

    Keyword Args:
        intent_update_module (TensorDictModuleBase, optional): run after the action is chosen. Defaults
            to ``intent_module.update_module()`` when the intent module has one (as
            :class:`~torchrl_fusion.modules.IntentLSTM` does, to advance its recurrent state).
        budget (TaskAdvantageBudget, optional): run before the fusion, which then chooses among the legal actions
            the episode's task-advantage budget allows (the env needs
            :class:`~torchrl_fusion.transforms.TaskBudgetTracker` to carry what is left of it). Defaults to none.
        **kwargs: the keyword arguments of :class:`PolicyFusion` (``task_temperature`` is required).

    Examples:
        >>> from tensordict.nn import TensorDictModule
        >>> from torchrl.envs import TransformedEnv
        >>> from torchrl_fusion.testing import LineWorldEnv
        >>> from torchrl_fusion.transforms import DynamicTemperature
        >>> env = TransformedEnv(LineWorldEnv(length=6), DynamicTemperature(t_min=0.1, t_max=2.0))
        >>> task = TensorDictModule(torch.nn.Linear(6, 3), ["observation"], ["action_value"])
        >>> intent = TensorDictModule(torch.nn.Linear(6, 3), ["observation"], ["intent_action_value"])
        >>> actor = FusedActor(task, intent, task_temperature=0.5)
        >>> rollout = env.rollout(4, actor)  # the goal, 5 cells away, cannot end it sooner
        >>> rollout["next", "intent_temperature"].shape
        torch.Size([4, 1])
    """

    def __init__(
        self,
        task_module: TensorDictModuleBase,
        intent_module: TensorDictModuleBase,
        *,
        intent_update_module: TensorDictModuleBase | None = None,
        budget: TaskAdvantageBudget | None = None,
        **kwargs,
    ) -> None:
        if budget is not None:
            keys = kwargs.get("keys") or FusionKeys()
            if budget.keys != keys:
                raise ValueError(f"the budget's keys {budget.keys} differ from the actor's {keys}: pass the same keys.")
            # The fusion chooses among the actions the budget allows (the env's legal ones among them).
            kwargs["keys"] = dataclasses.replace(keys, action_mask=keys.budget_action_mask)
        fusion = PolicyFusion(**kwargs)
        if intent_update_module is None and hasattr(intent_module, "update_module"):
            intent_update_module = intent_module.update_module()
        modules = [task_module, intent_module, *([budget] if budget is not None else []), fusion]
        if intent_update_module is not None:
            modules.append(intent_update_module)
        super().__init__(*modules)

    @property
    def policy_fusion(self) -> PolicyFusion:
        """The :class:`PolicyFusion` step of this actor."""
        return next(module for module in self.module if isinstance(module, PolicyFusion))

    @property
    def budget(self) -> TaskAdvantageBudget | None:
        """The :class:`~torchrl_fusion.modules.TaskAdvantageBudget` step of this actor, if it has one."""
        return next((module for module in self.module if isinstance(module, TaskAdvantageBudget)), None)
