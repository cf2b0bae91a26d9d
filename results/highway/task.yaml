# Highway task policy shared by every Highway table (Table 4, conflict, binary, η / T_max / α sweeps).
# configs/env/highway.yaml at a scale that fits 2 cores: 30k frames with 2 collector workers (≈ 12 minutes alone on the machine).
defaults:
  - /pipeline_schema
  - /_hydra
  - /env: highway
  - _self_
run:
  dir: results/highway/task
task:
  total_frames: 30000
  eps_anneal_frames: 15000
  learning_starts: 1000
