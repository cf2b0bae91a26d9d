# The Pong task policy shared by the Pong tables: configs/env/pong.yaml's DQN (MLP 256-512-512 on the 7 rescaled state values,
# 200k frames, ε annealed over the first 100k, a 0.1 bonus per return in its sampled batches).
defaults:
  - /pipeline_schema
  - /_hydra
  - /env: pong
  - _self_
run:
  dir: results/pong/task
task:
  total_frames: 300000       # env/pong.yaml: 200k (greedy score 0.36 there, 1,224 stored episodes)
fusion:
  # The committed tables are evaluated without a task-advantage budget (fusion.budget, docs/calibration.md).
  budget: null
