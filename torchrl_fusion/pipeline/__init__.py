"""The recipes' stages as library functions: train_task, train_vae, train_intent, train_morl, evaluate, run_pipeline."""

from torchrl_fusion.pipeline.actors import build_actor
from torchrl_fusion.pipeline.config import METHODS, ConfigError, apply_overrides, load_config, validate
from torchrl_fusion.pipeline.evaluation import evaluate
from torchrl_fusion.pipeline.intent import train_intent, train_vae
from torchrl_fusion.pipeline.morl import train_morl
from torchrl_fusion.pipeline.quickstart import run_pipeline
from torchrl_fusion.pipeline.task import train_task

__all__ = [
    "METHODS",
    "ConfigError",
    "apply_overrides",
    "build_actor",
    "evaluate",
    "load_config",
    "run_pipeline",
    "train_intent",
    "train_morl",
    "train_task",
    "train_vae",
    "validate",
]
