"""A replay-buffer transform for ensembles fitted on one set of stored transitions."""

from __future__ import annotations

from tensordict import TensorDictBase, unravel_key
from torchrl.envs.transforms import Transform

__all__ = ["ExpandMembers"]


class ExpandMembers(Transform):
    """Gives every sampled transition a member dimension, ``[B] → [B, members]``, for the entries stored once for all
    members (a replay-buffer transform): the observations every member of an ensemble reads are kept once in the
    storage, not once per member (a 500-float observation valued by 39 members over 60k stored steps is 9 GB).
    Entries that already carry the member dimension (each member's own target policy) are left as they are.

    Args:
        members (int): the ensemble's size.
        per_member (sequence of NestedKey): the entries stored with the member dimension already.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> sample = TensorDict({"observation": torch.zeros(4, 3), "own": torch.zeros(4, 2, 5)}, [4])
        >>> out = ExpandMembers(2, per_member=["own"])(sample)
        >>> out.shape, out["observation"].shape, out["own"].shape
        (torch.Size([4, 2]), torch.Size([4, 2, 3]), torch.Size([4, 2, 5]))
    """

    def __init__(self, members: int, per_member=()) -> None:
        super().__init__(in_keys=[], out_keys=[])
        self.members = int(members)
        self.per_member = [unravel_key(key) for key in per_member]

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        own = {key: tensordict.get(key) for key in self.per_member}
        shared = tensordict.exclude(*self.per_member)
        expanded = shared.unsqueeze(1).expand(shared.shape[0], self.members).contiguous()
        for key, value in own.items():
            expanded.set(key, value)
        return expanded
