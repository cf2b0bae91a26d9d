"""Where the intent model reads and writes in a tensordict."""

from __future__ import annotations

from dataclasses import dataclass

from tensordict.utils import NestedKey

__all__ = ["IntentKeys"]


@dataclass(frozen=True)
class IntentKeys:
    """Tensordict keys of :class:`IntentLSTM`.

    Attributes:
        observation: the state ``s_t`` (raw; :class:`IntentLSTM`'s ``feature_extractor`` maps it to features).
        extra_observations: further entries of the state, each flattened per step and concatenated after the
            flattened ``observation`` before the featuriser (e.g. a value the observation clips away). Needs an
            observation that is a vector per step. Defaults to none.
        action: the action taken ``a_t`` (read in sequence mode and by :class:`IntentStateUpdate`).
        mask: sequence mode: ``[B, T]`` boolean, ``True`` on the valid (unpadded) steps of each episode.
        is_init: step mode: ``True`` at the first step of an episode (``InitTracker``); resets the state.
        state: step mode: the carried cell state ``c_{t-1}`` (equal to ``h_{t-1}``), ``[*batch, H]``.
        state_candidates: step mode: ``c_t(a)`` for every candidate action, ``[*batch, n, H]`` (transient).
        value: sequence mode: the main head's prediction ``Q̃_t``, ``[B, T, 1]``.
        lookahead: sequence mode: the auxiliary head's ``β_t``, the prediction of ``Q̃_{t+δ}``, ``[B, T, 1]``.
        action_value: step mode: ``Q'(s_t, a)`` for every candidate action, ``[*batch, n]``.
        features: optional, both modes: the state features already computed, ``[*batch, F]``, read instead of
            running the featuriser on ``observation`` (written by :meth:`IntentLSTM.cache_features`).
        candidate_actions: continuous actions, step mode: the candidate actions whose ``Q'`` is computed,
            ``[*batch, K, d]`` (read by :class:`~torchrl_fusion.modules.ContinuousIntentLSTM`).
        candidate_index: continuous actions: the index of the candidate taken, ``[*batch]`` (read by the state
            update).
    """

    observation: NestedKey = "observation"
    extra_observations: tuple[NestedKey, ...] = ()
    action: NestedKey = "action"
    mask: NestedKey = "mask"
    is_init: NestedKey = "is_init"
    state: NestedKey = "intent_state"
    state_candidates: NestedKey = "intent_state_candidates"
    value: NestedKey = "intent_value"
    lookahead: NestedKey = "intent_value_lookahead"
    action_value: NestedKey = "intent_action_value"
    features: NestedKey = "intent_features"
    candidate_actions: NestedKey = "candidate_actions"
    candidate_index: NestedKey = "candidate_index"

    @property
    def state_entries(self) -> tuple[NestedKey, ...]:
        """Every entry of the state the featuriser reads: ``observation``, then ``extra_observations``."""
        return (self.observation, *self.extra_observations)
