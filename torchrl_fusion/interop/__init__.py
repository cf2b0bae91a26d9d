"""Bring a policy and its episodes from elsewhere, and hand ours to other tools.

- :func:`load_policy_weights`: a trained policy's weights (a ``QValueActor``'s or its network's state dict, or a
  ``TensorDict.memmap`` directory) into the task actor, with their SHA-256.
- :func:`read_replay_buffer` / :func:`export_replay_buffer`: torchrl replay buffers saved with ``dumps``, read
  without unpickling; the stored episodes as a buffer with a ``SliceSampler`` over episodes.
- :func:`read_minari` / :func:`export_minari`: local Minari datasets (the optional extra ``torchrl_fusion[minari]``).
- :func:`import_episodes`: any of these steps into a crash-safe :class:`~torchrl_fusion.data.TrajectoryStorage` in an
  environment's layout (signals its transforms derive recomputed; bad input named).
"""

from torchrl_fusion.interop.episodes import SCORE_KEY, StepLayout, import_episodes, step_layout, to_stored_steps
from torchrl_fusion.interop.minari_datasets import export_minari, read_minari
from torchrl_fusion.interop.policies import load_policy_weights, policy_sha256
from torchrl_fusion.interop.replay_buffers import export_replay_buffer, read_replay_buffer

__all__ = [
    "SCORE_KEY",
    "StepLayout",
    "export_minari",
    "export_replay_buffer",
    "import_episodes",
    "load_policy_weights",
    "policy_sha256",
    "read_minari",
    "read_replay_buffer",
    "step_layout",
    "to_stored_steps",
]
