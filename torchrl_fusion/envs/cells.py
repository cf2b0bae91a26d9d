"""A discrete observation (a cell index) as the networks read it, and the signals a wish reads from it."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import torch
from torchrl.data import Categorical, Unbounded
from torchrl.envs.transforms import Transform

__all__ = ["CellFeatures"]


class CellFeatures(Transform):
    """Replaces a cell index ``observation`` with its one-hot (``num_cells`` floats: what the Q-network and the intent
    model read) and records, for each named region, whether the agent stands in one of its cells (a boolean signal
    beside the step's result, for a wish to read).

    Args:
        num_cells (int): the observation's cell count (e.g. 48 for CliffWalking's 4 × 12 grid).
        regions (mapping): ``{signal: cells}``, each a sequence of cell indices.

    Examples:
        >>> from torchrl.envs import GymEnv, TransformedEnv
        >>> cliff = GymEnv("CliffWalking-v1", categorical_action_encoding=True)  # observation: the cell index
        >>> env = TransformedEnv(cliff, CellFeatures(48, {"on_start": [36]}))
        >>> td = env.reset()
        >>> td["observation"].shape, bool(td["on_start"])
        (torch.Size([48]), True)
    """

    def __init__(self, num_cells: int, regions: Mapping[str, Sequence[int]]) -> None:
        if isinstance(num_cells, bool) or int(num_cells) != num_cells or num_cells < 1:
            raise ValueError(f"num_cells must be a whole number >= 1, got {num_cells!r}.")
        outside = {name: [c for c in cells if not 0 <= int(c) < num_cells] for name, cells in regions.items()}
        outside = {name: cells for name, cells in outside.items() if cells}
        if outside:
            raise ValueError(f"regions name cells outside 0..{int(num_cells) - 1}: {outside}.")
        super().__init__(in_keys=["observation"], out_keys=["observation", *regions])
        self.num_cells = int(num_cells)
        self.regions = list(regions)
        for index, cells in enumerate(regions.values()):
            self.register_buffer(f"_region_{index}", torch.tensor([int(c) for c in cells], dtype=torch.long))

    def _features(self, tensordict):
        cell = tensordict.get("observation")
        if cell.is_floating_point():  # already one-hot (a transform applied twice)
            return tensordict
        for index, name in enumerate(self.regions):
            tensordict.set(name, torch.isin(cell, getattr(self, f"_region_{index}")).unsqueeze(-1))
        tensordict.set("observation", torch.nn.functional.one_hot(cell.long(), self.num_cells).float())
        return tensordict

    def _call(self, next_tensordict):
        return self._features(next_tensordict)

    def _reset(self, tensordict, tensordict_reset):
        return self._features(tensordict_reset)

    def transform_observation_spec(self, observation_spec):
        shape = observation_spec["observation"].shape
        device = observation_spec.device
        observation_spec["observation"] = Unbounded((*shape, self.num_cells), device=device)
        for name in self.regions:
            observation_spec[name] = Categorical(2, (*shape, 1), dtype=torch.bool, device=device)
        return observation_spec
