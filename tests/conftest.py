"""Settings shared by every test process."""

import os

import torch

# One torch (OpenMP) thread per test process. pytest-xdist runs one worker per logical CPU (pyproject.toml), and two
# OpenMP pools on one core spin against each other: on a 2-core machine, 250 updates of the credit-assignment LSTM
# took 124 s at 2 threads beside another busy process and 16 s at 1 (8 s at 2 threads, 10 s at 1, alone). The
# processes the tests start (recipes, forkserver children, Ray workers) inherit the variable.
os.environ["OMP_NUM_THREADS"] = "1"
torch.set_num_threads(1)
