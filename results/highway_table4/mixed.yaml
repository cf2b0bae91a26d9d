# Table 4, mixed mode: an intent model and a MORL baseline on the shared Highway task run's trajectories.
defaults:
  - /highway/task@_here_
  - _self_
run:
  dir: results/highway_table4/mixed
  inherit:
  - results/highway/task
intent:
  mode: mixed
  episodes: 2000   # scored episodes, as in the paper (the task run stores 2,000 or more)
morl:
  updates: 3000
evaluate:
  methods:
  - dqn
  - rudder
  - morl
  - dynamic
  seeds: 3
  episodes: 8
  num_envs: 2
fusion:
  # T_max chosen on tuning seeds 500-501 (2 × 10 episodes, never a reported seed) from 1 / 1.5 / 2.5 / 5 by one rule
  # for every mode: the most adherence among the values that keep ≥ 95 % of DQN's score there (DQN 33.5; here, with
  # the 12,000-update intent model: 36.8 lane-2 and 0.00 lane-0 steps, score 32.6; only T_max 5 also kept it, at 21.6
  # and 1.10; `recipes/tune_fusion.py`, REPRODUCTION.md, Highway). T_φ = 0.6, T_min = 0.3, η = 0, m = 1 as in the paper.
  t_task: 0.6
  t_min: 0.3
  t_max: 1.0
  eta: 0.0
  slope: 1.0
