"""Recipe: `train_intent`. Usage: python recipes/train_intent.py [--config grid|pong|highway|quickstart|<path>] [section.key=value ...]"""
from torchrl_fusion.pipeline.cli import main

if __name__ == "__main__":
    main("train_intent")
