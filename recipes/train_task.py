"""Recipe: `train_task`. Usage: python recipes/train_task.py [--config grid|pong|highway|quickstart|<path>] [section.key=value ...]"""
from torchrl_fusion.pipeline.cli import main

if __name__ == "__main__":
    main("train_task")
