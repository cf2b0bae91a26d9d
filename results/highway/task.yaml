# Highway task policy shared by every Highway table (Table 4, conflict, binary, η / T_max / α sweeps).
# configs/env/highway.yaml at a scale that fits 2 cores: 60k frames with 2 collector workers, ε annealed over the first
# half so that the storage holds the ≥ 2,000 varied episodes the paper's intent models learn from.
defaults:
  - /pipeline_schema
  - /_hydra
  - /env: highway
  - _self_
run:
  dir: results/highway/task
task:
  total_frames: 60000
  eps_anneal_frames: 30000
  learning_starts: 1000
fusion:
  # The committed tables are evaluated without a task-advantage budget (fusion.budget, docs/calibration.md).
  budget: null
