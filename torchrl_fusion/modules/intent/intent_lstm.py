"""The intent model: FiLM + RUDDER LSTM with a main and a look-ahead head, as a TensorDictModule."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase, unravel_key
from tensordict.nn import TensorDictModuleBase
from torch import nn
from torchrl.data import TensorSpec, Unbounded
from torchrl.modules import recurrent_mode

from torchrl_fusion.modules.actions import action_space_name, action_to_index, take_along_action
from torchrl_fusion.modules.intent.film import FiLM
from torchrl_fusion.modules.intent.keys import IntentKeys
from torchrl_fusion.modules.intent.rudder_cell import RUDDERCell
from torchrl_fusion.modules.keys import set_derived

__all__ = ["IntentLSTM", "IntentStateUpdate"]


def _head(hidden_size: int, head_hidden: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(hidden_size, head_hidden), nn.LeakyReLU(0.2), nn.Linear(head_hidden, 1))


class IntentLSTM(TensorDictModuleBase):
    """RUDDER return decomposition of trajectory scores: ``Q'(s, a)`` from the user's feedback.

    At step ``t`` the state features ``s_t`` are conditioned on the action by :class:`FiLM`, fed to a
    :class:`RUDDERCell` (64 units by default), and two heads (``H → 32 → 1``, LeakyReLU 0.2) read the
    state: the main head predicts the trajectory's score ``Q̃_t`` and the auxiliary head ``β_t``
    predicts ``Q̃_{t+δ}``.

    **Sequence mode** (inside :func:`torchrl.modules.set_recurrent_mode`, or ``default_recurrent_mode=True``),
    for training and analyses. Input: a ``[B, T]`` tensordict of padded episodes, each row one episode
    starting at its first step, with ``keys.observation``, ``keys.action`` and the validity mask
    ``keys.mask`` (optional: all valid); a row may also hold several episodes delimited by ``keys.is_init`` (a raw
    collector batch), which are then split, as torchrl's ``LSTMModule`` does. Output: ``keys.value`` (``Q̃``) and ``keys.lookahead`` (``β``),
    ``[B, T, 1]``, zero on padded steps.

    **Step mode** (default), inside actors and collectors. Input: ``keys.observation`` and the carried
    state ``keys.state`` (zeroed where ``keys.is_init``; absent only at a first step, else an error: without the
    primer below every step would silently start from a zero state). Output:
    ``keys.action_value``, ``Q'(s_t, a)`` for every candidate ``a``, computed from the same state in
    one batched call (``[*batch, n]``), and the candidate states. :meth:`update_module` then advances
    the state with the action actually taken (``("next", keys.state)``); :class:`~torchrl_fusion.modules.FusedActor`
    wires it automatically. The per-step cost does not depend on ``t``: no prefix is re-run.
    ``Q'(s_t, a_t)`` in step mode equals ``Q̃_t`` in sequence mode on the same trajectory.

    Register the state with the environment through :meth:`make_tensordict_primer` (and add an
    ``InitTracker`` for ``is_init``), as for torchrl's ``LSTMModule``.

    Args:
        num_features (int): size ``F`` of the state features (the featuriser's output size, if any).
        num_actions (int): number of discrete actions ``n``.

    Keyword Args:
        hidden_size (int, optional): LSTM units. Defaults to 64.
        head_hidden (int, optional): hidden units of each head. Defaults to 32.
        feature_extractor (nn.Module, optional): maps an observation batch ``[N, *obs_shape]`` to
            ``[N, F]``, e.g. a pretrained VAE's latent mean (:meth:`~torchrl_fusion.modules.VAE.mean_encoder`).
            Defaults to flattening the observation.
        action_space (str or TensorSpec, optional): encoding of ``keys.action``. Defaults to ``"categorical"``.
        keys (IntentKeys, optional): tensordict keys.
        default_recurrent_mode (bool, optional): mode used when ``set_recurrent_mode`` is not active.
            Defaults to ``False`` (step mode).

    Examples:
        >>> from tensordict import TensorDict
        >>> from torchrl.modules import set_recurrent_mode
        >>> model = IntentLSTM(num_features=5, num_actions=3)
        >>> episodes = TensorDict({"observation": torch.randn(2, 7, 5), "action": torch.randint(3, (2, 7)),
        ...                        "mask": torch.ones(2, 7, dtype=torch.bool)}, batch_size=[2, 7])
        >>> with set_recurrent_mode(True):
        ...     model(episodes)["intent_value"].shape
        torch.Size([2, 7, 1])
        >>> first_step = TensorDict({"observation": torch.randn(4, 5), "is_init": torch.ones(4, 1, dtype=torch.bool)}, [4])
        >>> model(first_step)["intent_action_value"].shape
        torch.Size([4, 3])
    """

    def __init__(
        self,
        num_features: int,
        num_actions: int,
        *,
        hidden_size: int = 64,
        head_hidden: int = 32,
        feature_extractor: nn.Module | None = None,
        action_space: str | TensorSpec = "categorical",
        keys: IntentKeys | None = None,
        default_recurrent_mode: bool = False,
    ) -> None:
        super().__init__()
        if num_features < 1 or num_actions < 1:
            raise ValueError(f"num_features and num_actions must be >= 1, got {num_features} and {num_actions}.")
        self.num_features = int(num_features)
        self.num_actions = int(num_actions)
        self.hidden_size = int(hidden_size)
        self.keys = keys = keys if keys is not None else IntentKeys()
        self.action_space = action_space_name(action_space)
        self.default_recurrent_mode = bool(default_recurrent_mode)
        self.feature_extractor = feature_extractor if feature_extractor is not None else nn.Flatten(start_dim=1)
        self.film = self._make_film(num_features, num_actions)
        self.cell = RUDDERCell(num_features, hidden_size)
        self.value_head = _head(hidden_size, head_hidden)
        self.lookahead_head = _head(hidden_size, head_hidden)
        # The step-mode (actor) interface; sequence mode also reads keys.action/keys.mask
        # and writes keys.value/keys.lookahead.
        self.in_keys = [*keys.state_entries, keys.state, keys.is_init]
        self.out_keys = [keys.action_value, keys.state_candidates]

    def _make_film(self, num_features: int, num_actions: int) -> nn.Module:
        """The action conditioning: :class:`FiLM` of the repeated one-hot of a discrete action."""
        return FiLM(num_features, num_actions)

    is_causal = True
    """Step ``t``'s outputs read steps ``≤ t`` only: a loss may cut a batch's trailing padding (
    :class:`~torchrl_fusion.objectives.RUDDERLoss` does)."""

    @property
    def recurrent_mode(self) -> bool:
        mode = recurrent_mode()
        return self.default_recurrent_mode if mode is None else bool(mode)

    def observation(self, tensordict: TensorDictBase) -> torch.Tensor:
        """The raw state the featuriser reads: ``keys.observation``, with ``keys.extra_observations`` (each flattened
        per step) concatenated after it when there are any. ``[*batch, *obs_shape]`` or ``[*batch, D]``."""
        entries = self.keys.state_entries
        values = [tensordict.get(key, None) for key in entries]  # one lookup per entry: this runs at every actor step
        missing = [key for key, value in zip(entries, values) if value is None]
        if missing:
            raise KeyError(
                f"the intent model reads the state from {list(entries)}, but the tensordict has no "
                f"{missing} (its keys: {sorted(map(str, tensordict.keys(True, True)))})."
            )
        if len(values) == 1:
            return values[0]
        batch = tensordict.batch_size
        parts = []
        for key, value in zip(entries, values):
            if value.shape[: len(batch)] != batch or value.ndim > len(batch) + 1:
                raise ValueError(
                    f"state entry {key!r} has shape {tuple(value.shape)}; with extra_observations every state entry "
                    f"must be [*batch] or [*batch, d] for batch size {tuple(batch)}."
                )
            parts.append(value.reshape(*batch, -1).to(self.film.scale.weight.dtype))
        return torch.cat(parts, dim=-1)

    def features(self, observation: torch.Tensor, batch_shape: torch.Size) -> torch.Tensor:
        """State features ``[*batch_shape, F]`` of an observation batch ``[*batch_shape, *obs_shape]``."""
        if observation.shape[: len(batch_shape)] != batch_shape:
            raise ValueError(
                f"observation {self.keys.observation!r} of shape {tuple(observation.shape)} does not start with the "
                f"batch shape {tuple(batch_shape)}."
            )
        flat = observation.reshape(-1, *observation.shape[len(batch_shape) :])
        if flat.is_floating_point() and not bool(torch.isfinite(flat).all()):
            raise ValueError(
                f"observation {self.keys.observation!r} holds NaN or Inf values; the intent model needs finite "
                f"observations (check the env, or the stored trajectories)."
            )
        features = self.feature_extractor(flat.to(self.film.scale.weight.dtype))
        if features.ndim != 2 or features.shape[-1] != self.num_features:
            raise ValueError(
                f"the state features have shape {tuple(features.shape)} (from observation {self.keys.observation!r} "
                f"of shape {tuple(observation.shape)}) but the model expects {self.num_features} features per step."
            )
        return features.reshape(*batch_shape, self.num_features)

    @property
    def featuriser_is_frozen(self) -> bool:
        """Whether the featuriser has weights and none of them trains (a pretrained VAE's encoder): its features of a
        fixed data set can then be computed once (:meth:`cache_features`)."""
        weights = list(self.feature_extractor.parameters())
        return bool(weights) and not any(w.requires_grad for w in weights)

    @torch.no_grad()
    def cache_features(self, tensordict: TensorDictBase, chunk_size: int = 2048) -> TensorDictBase:
        """Writes the state features of ``tensordict``'s observations under ``keys.features`` (in place, returned).

        Both modes then read them instead of running the featuriser, so that training on a fixed set of episodes
        runs a convolutional featuriser once rather than at every update. The featuriser runs on ``chunk_size``
        observations at a time. Refused unless :attr:`featuriser_is_frozen`: trained features would go stale.
        """
        if not self.featuriser_is_frozen:
            raise ValueError(
                "cache_features needs a frozen featuriser (weights, none trainable): cached features of a trained or "
                "weightless one would be stale or save nothing."
            )
        observation = self.observation(tensordict)
        batch = tensordict.batch_size
        flat = observation.reshape(-1, *observation.shape[len(batch) :])
        if flat.shape[0] == 0:
            raise ValueError(f"cache_features got an empty batch (batch size {tuple(batch)}).")
        parts = [self.features(part, part.shape[:1]) for part in flat.split(chunk_size)]
        features = torch.cat(parts).reshape(*batch, self.num_features)
        tensordict.set(self.keys.features, features)
        return tensordict

    def _state_features(self, tensordict: TensorDictBase) -> torch.Tensor:
        """The cached features (``keys.features``) when the tensordict has them, else the featuriser's."""
        cached = tensordict.get(self.keys.features, None)
        if cached is None:
            return self.features(self.observation(tensordict), tensordict.batch_size)
        expected = (*tensordict.batch_size, self.num_features)
        if cached.shape != expected:
            raise ValueError(
                f"cached features {self.keys.features!r} have shape {tuple(cached.shape)}, expected {expected}."
            )
        return cached

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        if tensordict.batch_size.numel() == 0:
            raise ValueError(f"IntentLSTM got an empty batch (batch size {tuple(tensordict.batch_size)}).")
        if self.recurrent_mode:
            return self._forward_sequence(tensordict)
        return self._forward_step(tensordict)

    # -- sequence mode ------------------------------------------------------------------------
    def _valid_mask(self, tensordict: TensorDictBase) -> torch.Tensor | None:
        mask = tensordict.get(self.keys.mask, None)
        if mask is None:
            return None
        if mask.dtype != torch.bool:
            raise ValueError(f"mask {self.keys.mask!r} must be boolean, got {mask.dtype}.")
        mask = mask.reshape(tensordict.batch_size)
        empty = ~mask.any(-1)
        if empty.any():
            raise ValueError(f"mask {self.keys.mask!r} marks no valid step in row {int(empty.nonzero()[0])}.")
        hole = mask[:, 1:] & ~mask[:, :-1]
        if hole.any():
            row, step = (int(i) for i in hole.nonzero()[0])
            raise ValueError(
                f"mask {self.keys.mask!r} has a hole in row {row}: step {step} is padding but step {step + 1} is "
                f"valid; each row must be one episode, valid steps first, then padding."
            )
        return mask

    def _forward_sequence(self, tensordict: TensorDictBase) -> TensorDictBase:
        keys = self.keys
        if tensordict.ndim == 1:  # a single episode [T]
            return self._forward_sequence(tensordict.unsqueeze(0)).squeeze(0)
        if tensordict.ndim != 2:
            raise ValueError(
                f"sequence mode expects a [B, T] tensordict of episodes, got batch size {tuple(tensordict.batch_size)}."
            )
        mask = self._valid_mask(tensordict)
        is_init = tensordict.get(keys.is_init, None)
        if is_init is not None:
            restarts = is_init.reshape(tensordict.batch_size)[:, 1:]
            if mask is not None:
                restarts = restarts & mask[:, 1:]
            if restarts.any():  # rows of a raw collector batch: several episodes per row, split on is_init
                return self._forward_split(tensordict, is_init.reshape(tensordict.batch_size), mask)
        features = self._state_features(tensordict)
        states = self.cell.scan(self.cell.cell_input(self._condition_on_actions_taken(features, tensordict, mask)))
        value = self.value_head(states)
        lookahead = self.lookahead_head(states)
        if mask is not None:
            valid = mask.unsqueeze(-1)
            value = torch.where(valid, value, 0.0)
            lookahead = torch.where(valid, lookahead, 0.0)
        tensordict.set(keys.value, value)
        tensordict.set(keys.lookahead, lookahead)
        return tensordict

    def _condition_on_actions_taken(
        self, features: torch.Tensor, tensordict: TensorDictBase, mask: torch.Tensor | None
    ) -> torch.Tensor:
        """Sequence mode: the features ``[B, T, F]`` conditioned on the actions taken (FiLM of the action index)."""
        action = tensordict.get(self.keys.action)
        if mask is not None and self.action_space == "categorical":
            action = torch.where(mask.reshape(action.shape[:2] + (1,) * (action.ndim - 2)), action, 0)
        index = action_to_index(
            action, self.action_space, tensordict.batch_size, self.num_actions, repr(self.keys.action)
        )
        return self.film(features, index)

    def _condition_on_candidates(self, features: torch.Tensor, tensordict: TensorDictBase) -> torch.Tensor:
        """Step mode: the features ``[*batch, F]`` conditioned on every candidate action, ``[*batch, n, F]``."""
        return self.film.all_actions(features)

    def _candidate_cell_inputs(self, features: torch.Tensor, tensordict: TensorDictBase) -> torch.Tensor:
        """Step mode: the cell inputs ``ci`` of every candidate action, ``[*batch, n, H]``."""
        return self.cell.cell_input(self._condition_on_candidates(features, tensordict))

    def _forward_split(
        self, tensordict: TensorDictBase, is_init: torch.Tensor, mask: torch.Tensor | None
    ) -> TensorDictBase:
        """Sequence mode over rows that hold several episodes (``is_init`` set inside a row), as torchrl's
        ``LSTMModule`` does: the episodes are cut out, padded to one per row, run, and written back in place."""
        keys = self.keys
        batch, horizon = tensordict.batch_size
        valid = mask if mask is not None else torch.ones_like(is_init)
        starts = is_init.clone()
        starts[:, 0] = True  # every row starts an episode: one that began before the batch, or a new one
        starts &= valid
        flat_starts = starts.reshape(-1)
        segment = torch.cumsum(flat_starts.long(), 0) - 1  # the episode of every step, row-major
        first = flat_starts.nonzero().squeeze(-1)  # flat index of each episode's first step
        position = torch.arange(batch * horizon) - first[segment]
        lengths = torch.zeros(len(first), dtype=torch.long).index_add_(0, segment, valid.reshape(-1).long())
        longest = int(lengths.max())
        offsets = torch.arange(longest)
        index = (first.unsqueeze(-1) + offsets).clamp_max(batch * horizon - 1)  # [episodes, longest]
        episodes = tensordict.reshape(-1)[index].exclude(keys.is_init)
        episodes.set(keys.mask, offsets < lengths.unsqueeze(-1))
        episodes = self._forward_sequence(episodes)
        keep = valid.reshape(-1)
        out = {}
        for key in (keys.value, keys.lookahead):
            values = episodes.get(key)[segment.clamp_min(0), position.clamp(0, longest - 1)]
            out[key] = torch.where(keep.unsqueeze(-1), values, 0.0).reshape(batch, horizon, -1)
        for key, value in out.items():
            tensordict.set(key, value)
        return tensordict

    # -- step mode ----------------------------------------------------------------------------
    def _forward_step(self, tensordict: TensorDictBase) -> TensorDictBase:
        keys = self.keys
        batch_shape = tensordict.batch_size
        features = self._state_features(tensordict)
        state = tensordict.get(keys.state, None)
        is_init = tensordict.get(keys.is_init, None)
        if state is None:
            if is_init is None or not bool(is_init.all()):
                # Without the primer the state written at ("next", state) is dropped by rollouts and collectors, and
                # every step would silently start from zeros.
                raise KeyError(
                    f"IntentLSTM's carried state {keys.state!r} is not in the tensordict at a step that does not start "
                    f"an episode; add intent.make_tensordict_primer() and an InitTracker() to the env's transforms "
                    f"(or pass {keys.is_init!r}=True at a first step)."
                )
            state = features.new_zeros((*batch_shape, self.hidden_size))
        elif state.shape != (*batch_shape, self.hidden_size):
            raise ValueError(
                f"state {keys.state!r} has shape {tuple(state.shape)}, expected {(*batch_shape, self.hidden_size)}."
            )
        if is_init is not None:
            state = torch.where(is_init.reshape(*batch_shape, 1), 0.0, state)
        candidates = self.cell.step(self._candidate_cell_inputs(features, tensordict), state)
        set_derived(tensordict, keys.action_value, self.value_head(candidates).squeeze(-1))
        set_derived(tensordict, keys.state_candidates, candidates)
        return tensordict

    def update_module(self) -> IntentStateUpdate:
        """The module that advances the carried state with the action taken (run after the action is chosen)."""
        return IntentStateUpdate(self.num_actions, action_space=self.action_space, keys=self.keys)

    def make_tensordict_primer(self):
        """A ``TensorDictPrimer`` registering the carried state (zeros at every reset) with the environment."""
        from torchrl.envs.transforms import TensorDictPrimer

        return TensorDictPrimer({self.keys.state: Unbounded(shape=(self.hidden_size,))}, expand_specs=True)


class IntentStateUpdate(TensorDictModuleBase):
    """Selects the candidate state of the action taken: writes ``("next", keys.state) = c_t(a_t)``.

    Removes the transient candidate states from the tensordict, so rollouts do not store them.
    """

    def __init__(self, num_actions: int, *, action_space: str = "categorical", keys: IntentKeys | None = None) -> None:
        super().__init__()
        self.keys = keys = keys if keys is not None else IntentKeys()
        self.num_actions = int(num_actions)
        self.action_space = action_space_name(action_space)
        self.in_keys = [keys.state_candidates, keys.action]
        self.out_keys = [unravel_key(("next", keys.state))]

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        candidates = tensordict.pop(self.keys.state_candidates)
        action = tensordict.get(self.keys.action)
        taken = take_along_action(
            candidates, action, self.action_space, tensordict.batch_size, repr(self.keys.action), dim=-2
        )
        tensordict.set(self.out_keys[0], taken)
        return tensordict
