"""The quickstart: the whole pipeline on the grid at a small scale, printing the results table.

Usage: python recipes/quickstart.py [--config quickstart] [section.key=value ...]
"""
from torchrl_fusion.pipeline.cli import main

if __name__ == "__main__":
    main("quickstart")
