"""Labelling by people: a local web app over a run's stored episodes, and the scores or comparisons it writes."""

from torchrl_fusion.labelling.app import episode_frames, episode_gif, make_app
from torchrl_fusion.labelling.labels import LabelStore, labelling_queue, pair_queue
from torchrl_fusion.labelling.serve import LABEL, build_labelling, serve_labelling

__all__ = [
    "LABEL",
    "LabelStore",
    "build_labelling",
    "episode_frames",
    "episode_gif",
    "labelling_queue",
    "make_app",
    "pair_queue",
    "serve_labelling",
]
