"""Which stored episodes are compared with which: one draw of pairs for the simulated user and the labelling app."""

from __future__ import annotations

import torch

__all__ = ["draw_pairs"]


def draw_pairs(num_episodes: int, count: int, generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
    """``count`` pairs ``(first, second)`` of distinct positions among ``num_episodes`` episodes, drawn uniformly.

    The first of each pair is any episode, the second another one (an offset of 1 to ``num_episodes − 1`` from the
    first), so a pair never compares an episode with itself. A pair may repeat across the ``count``.

    Args:
        num_episodes (int): how many episodes the positions index (at least 2).
        count (int): how many pairs.
        generator (torch.Generator): the draw's random state (consumed: two ``randint`` calls).

    Examples:
        >>> first, second = draw_pairs(5, 100, torch.Generator().manual_seed(0))
        >>> bool((first != second).all()), int(torch.cat([first, second]).max()) < 5
        (True, True)
    """
    if num_episodes < 2:
        raise ValueError(f"pairs compare two distinct episodes: {num_episodes} episode(s) to draw from.")
    if count < 1:
        raise ValueError(f"the number of pairs must be positive, got {count}.")
    first = torch.randint(num_episodes, (count,), generator=generator)
    second = (first + 1 + torch.randint(num_episodes - 1, (count,), generator=generator)) % num_episodes
    return first, second
