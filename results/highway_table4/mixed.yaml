# Table 4, mixed mode: an intent model and a MORL baseline on the shared Highway task run's trajectories.
defaults: ../highway/task.yaml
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
