"""The whole method from Python, without the recipes: one object over a run directory, one call per stage.

Each call is the stage function the recipes run (:mod:`torchrl_fusion.pipeline`), on a config built from the
arguments (every other setting keeps its default, or comes from ``config`` and ``overrides``); what a stage writes
to the run directory is what the recipes would write, so the two can be mixed.
"""

from __future__ import annotations

import copy
import os
from pathlib import Path
from typing import Sequence

from tensordict.nn import TensorDictModuleBase
from torchrl.envs import Compose, EnvBase

from torchrl_fusion.pipeline import apply_overrides, load_config, validate
from torchrl_fusion.pipeline.actors import build_actor
from torchrl_fusion.pipeline.calibration import resolve_fusion
from torchrl_fusion.pipeline.evaluation import evaluate
from torchrl_fusion.pipeline.factories import build_env, registration, uses_vae
from torchrl_fusion.pipeline.fusion_intent import intent_module_for
from torchrl_fusion.pipeline.fusion_settings import FusionSettings, FusionTransforms
from torchrl_fusion.pipeline.intent import train_intent, train_vae
from torchrl_fusion.pipeline.morl import train_morl
from torchrl_fusion.pipeline.task import load_task_actor, train_task
from torchrl_fusion.pipeline.verdicts import verdict_block

__all__ = ["Personalisation"]


class Personalisation:
    """Personalise a task policy to a user's wish: the task policy, the intent model, the fused actor.

    Args:
        run_dir (path): the run directory every stage reads and writes (``run.dir``).

    Keyword Args:
        registration (str or dict, optional): the environment (``env.registration``): a registration function's
            import path (``"cartpole_wish.cartpole"``) or a node ``{"_target_": ..., **options}``. Defaults to the
            config's (the 2D navigation grid).
        wish (str, optional): the registration's wish to follow (``intent.mode``).
        policy (path, optional): a task policy trained elsewhere (``task.policy``: a state dict or a
            ``TensorDict.memmap`` directory) — imported by :meth:`task` instead of training a DQN.
        episodes (dict, optional): its episodes (``task.episodes``):
            ``{"format": "minari", "dataset_id": ..., "path": ...}`` or ``{"format": "replay_buffer", "path": ...}``.
        score_file (path, optional): a user's scores of stored episodes (``intent.score_file``); without it the
            simulated human scores them from the wish.
        pair_file (path, optional): a user's comparisons of stored episodes instead (``intent.pair_file``, e.g. the
            labelling app's ``labels/comparisons.json``); sets ``intent.feedback=pairwise``.
        config (str or path, optional): the base config, ``"config"`` (the defaults), ``"quickstart"`` or a YAML
            file. Defaults to ``"config"``.
        overrides (sequence of str, optional): hydra overrides on top (``"intent.updates=2000"``).

    Examples:
        .. code-block:: python

            from torchrl.collectors import Collector
            from torchrl_fusion.personalise import Personalisation

            run = Personalisation(
                "runs/mine", registration="cartpole_wish.cartpole", wish="right", policy="dqn.pt",
                episodes={"format": "minari", "dataset_id": "user/cartpole-dqn-v0", "path": "minari"},
            )
            run.task()                     # imports the policy and its episodes (or trains a DQN)
            run.intent()                   # scores episodes (the simulated human, or score_file) and trains RUDDER
            actor, transforms = run.fused_actor()          # calibrated from the stored episodes
            env = run.make_env(num_envs=8, seed=0)         # the env with those transforms
            collector = Collector(env, actor, frames_per_batch=800, total_frames=8000)
            evaluation = run.evaluate()                    # every method on the env
            print(evaluation["table"], *evaluation["verdict"], sep="\\n")  # the table, the verdict with intervals
    """

    def __init__(
        self,
        run_dir: str | os.PathLike,
        *,
        registration: str | dict | None = None,
        wish: str | None = None,
        policy: str | os.PathLike | None = None,
        episodes: dict | None = None,
        score_file: str | os.PathLike | None = None,
        pair_file: str | os.PathLike | None = None,
        config: str | os.PathLike = "config",
        overrides: Sequence[str] = (),
    ) -> None:
        settings = load_config(config, list(overrides))
        settings["run"]["dir"] = str(run_dir)
        if registration is not None:
            settings["env"]["registration"] = (
                {"_target_": registration} if isinstance(registration, str) else dict(registration)
            )
        if wish is not None:
            settings["intent"]["mode"] = wish
        if policy is not None:
            settings["task"]["policy"] = str(policy)
        if episodes is not None:
            settings["task"]["episodes"] = dict(episodes)
        if score_file is not None:
            settings["intent"]["score_file"] = str(score_file)
        if pair_file is not None:
            settings["intent"].update(feedback="pairwise", pair_file=str(pair_file))
        self.config = validate(settings)

    @property
    def run_dir(self) -> Path:
        return Path(self.config["run"]["dir"])

    def task(self) -> dict:
        """The task policy: imported (``policy`` and ``episodes``) or a DQN trained, its episodes stored."""
        return train_task(self.config)

    def intent(self) -> dict:
        """The intent model: stored episodes scored, RUDDER trained on them (the VAE first, for pixels)."""
        if uses_vae(self.config):
            train_vae(self.config)
        return train_intent(self.config)

    def morl(self) -> dict:
        """The MORL baseline: a DQN on the stored transitions relabelled with the intent model's reward."""
        return train_morl(self.config)

    def fusion_settings(self) -> tuple[dict, dict]:
        """The fusion settings (temperatures, ``η``, ``m``) — calibrated from the stored episodes unless set — and
        where each came from (see :func:`~torchrl_fusion.pipeline.calibration.resolve_fusion`)."""
        config, sources = resolve_fusion(self.config)
        return config["fusion"], sources

    def fused_actor(self, method: str = "dynamic") -> tuple[TensorDictModuleBase, Compose]:
        """The fused actor (``method``: ``"dynamic"``, ``"static"``, ``"dqn"``, ``"rudder"``, …) and the transforms
        an env needs under it (``InitTracker``, ``DynamicTemperature`` and the intent state's primer)."""
        settings, intent = self._settings_and_intent(method)
        morl = load_task_actor(self.config, "morl") if method == "morl" else None
        task = load_task_actor(self.config)
        actor = build_actor(settings, method, task, intent, morl, action_space=registration(self.config).action_space)
        return actor, FusionTransforms.for_actor(settings, intent, method).build()

    def _settings_and_intent(self, method: str):
        """The resolved settings and the intent module ``method`` reads (the values the calibration chose)."""
        resolved, sources = resolve_fusion(self.config)
        return FusionSettings.from_config(resolved, sources["settings"]), intent_module_for(resolved, method)

    def make_env(self, num_envs: int = 1, seed: int = 0, method: str = "dynamic") -> EnvBase:
        """The registration's env with the transforms of :meth:`fused_actor`'s ``method``."""
        settings, intent = self._settings_and_intent(method)
        return build_env(self.config, num_envs, seed, fusion=FusionTransforms.for_actor(settings, intent, method))

    def evaluate(self, overrides: Sequence[str] = ()) -> dict:
        """Every method of ``evaluate.methods`` on the env (``evaluate.seeds`` × ``evaluate.episodes``), written to
        ``evaluation/`` as ``recipes/evaluate.py`` writes it: the evaluation's payload (``"results"``: method →
        metric → statistics, ``"table"``: the markdown table, the fusion settings, …) and ``"verdict"``, the lines
        of the verdict block with 95 % intervals."""
        config = apply_overrides(self.config, overrides) if overrides else copy.deepcopy(self.config)
        result = evaluate(config)
        return {**result, "verdict": verdict_block(config, result)}
