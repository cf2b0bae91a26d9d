"""The fused actor for continuous actions: a SAC task policy, an intent model of ``Q'(s, a)``, sampled fusion."""

from __future__ import annotations

from tensordict.nn import TensorDictModuleBase, TensorDictSequential
from torchrl.data import TensorSpec
from torchrl.envs.utils import ExplorationType

from torchrl_fusion.modules.gaussian_fusion import ContinuousFusionKeys
from torchrl_fusion.modules.sampled_fusion import CandidateSampler, SampledPolicyFusion

__all__ = ["ContinuousFusedActor"]


class ContinuousFusedActor(TensorDictSequential):
    """Dynamic policy fusion for continuous actions, as one actor.

    Runs, in order: the task policy's module (writes the pre-tanh ``loc`` and ``scale`` of a tanh-Gaussian, e.g.
    ``sac_actor.module[0]`` of a torchrl SAC ``ProbabilisticActor``), a :class:`~torchrl_fusion.modules.CandidateSampler`
    (``K`` candidate actions from ``N(μ, 2T_φσ²)``, the task's mode first), the intent model (``Q'(s, a_k)`` for every
    candidate, e.g. :class:`~torchrl_fusion.modules.ContinuousIntentLSTM`), a
    :class:`~torchrl_fusion.modules.SampledPolicyFusion` (the action) and the intent model's state update. With
    :class:`~torchrl_fusion.transforms.DynamicTemperature` on the env, unchanged, it is the paper's dynamic fusion on
    continuous actions: ``g`` accumulates ``r'`` of the candidate taken.

    ============================  ====================================================
    method                        configuration
    ============================  ====================================================
    dynamic fusion                ``intent_temperature=None`` + ``DynamicTemperature``
    static fusion                 ``intent_temperature=T``
    intent policy alone (RUDDER)  ``fusion="intent"`` (candidates drawn uniformly)
    task policy alone (SAC)       the SAC actor itself
    ============================  ====================================================

    Args:
        task_module (TensorDictModuleBase): writes ``keys.loc`` and ``keys.scale``.
        intent_module (TensorDictModuleBase): reads ``keys.candidate_actions``, writes ``keys.intent_action_value``.
        action_spec (TensorSpec): the env's bounded action spec.

    Keyword Args:
        task_temperature (float): ``T_φ > 0``.
        intent_temperature (float, optional): a fixed ``T_ψ`` (static fusion); ``None`` (default) is dynamic.
        num_candidates (int, optional): ``K``. Defaults to 32.
        fusion (str, optional): ``"geometric"`` (default) or ``"intent"``.
        intent_update_module (TensorDictModuleBase, optional): defaults to ``intent_module.update_module()``.
        keys (ContinuousFusionKeys, optional): tensordict keys.
        default_interaction_type (ExplorationType, optional): defaults to ``DETERMINISTIC`` (the fused mode).

    Examples:
        >>> import torch
        >>> from tensordict.nn import TensorDictModule, NormalParamExtractor
        >>> from torchrl.envs import InitTracker, TransformedEnv, Compose
        >>> from torchrl_fusion.envs import PointNavigationEnv
        >>> from torchrl_fusion.modules import ContinuousIntentLSTM
        >>> from torchrl_fusion.transforms import DynamicTemperature
        >>> base = PointNavigationEnv()
        >>> intent = ContinuousIntentLSTM(num_features=4, action_dim=2, action_spec=base.action_spec)
        >>> env = TransformedEnv(base, Compose(InitTracker(), intent.make_tensordict_primer(),
        ...                                    DynamicTemperature(t_min=0.1, t_max=2.0)))
        >>> task = TensorDictModule(torch.nn.Sequential(torch.nn.Linear(4, 4), NormalParamExtractor()),
        ...                         ["observation"], ["loc", "scale"])
        >>> actor = ContinuousFusedActor(task, intent, base.action_spec, task_temperature=1.0)
        >>> rollout = env.rollout(5, actor)
        >>> rollout["action"].shape, rollout["next", "intent_temperature"].shape
        (torch.Size([5, 2]), torch.Size([5, 1]))
    """

    def __init__(
        self,
        task_module: TensorDictModuleBase,
        intent_module: TensorDictModuleBase,
        action_spec: TensorSpec,
        *,
        task_temperature: float,
        intent_temperature: float | None = None,
        num_candidates: int = 32,
        fusion: str = "geometric",
        intent_update_module: TensorDictModuleBase | None = None,
        keys: ContinuousFusionKeys | None = None,
        default_interaction_type: ExplorationType = ExplorationType.DETERMINISTIC,
    ) -> None:
        keys = keys if keys is not None else ContinuousFusionKeys()
        sampler = CandidateSampler(
            num_candidates,
            task_temperature,
            action_spec=action_spec,
            proposal="uniform" if fusion == "intent" else "task",
            keys=keys,
        )
        fusion_module = SampledPolicyFusion(
            task_temperature,
            intent_temperature=intent_temperature,
            fusion=fusion,
            keys=keys,
            default_interaction_type=default_interaction_type,
        )
        if intent_update_module is None and hasattr(intent_module, "update_module"):
            intent_update_module = intent_module.update_module()
        modules = [task_module, sampler, intent_module, fusion_module]
        if intent_update_module is not None:
            modules.append(intent_update_module)
        super().__init__(*modules)

    @property
    def policy_fusion(self) -> SampledPolicyFusion:
        """The :class:`SampledPolicyFusion` step of this actor."""
        return self.module[3]
