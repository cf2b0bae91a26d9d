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
  episodes: 600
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
  # Tuned: T_max = 1.5 instead of the paper's 5 — the intent Q' spread is ≈ 0.6, so at T_ψ ≈ T_max / 2 = 2.5 the
  # intent policy is nearly uniform (results/highway_tmax); dynamic at T_max = 1 / 1.5 / 2 in every mode is in
  # REPRODUCTION.md (1.5 keeps ≥ 94 % of DQN's score in all three). T_φ = 0.6, T_min = 0.3, η = 0, m = 1 as in the paper.
  t_task: 0.6
  t_min: 0.3
  t_max: 1.5
  eta: 0.0
  slope: 1.0
