# Dynamic fusion, preference mode, slope 1, T_max 1.0, η 0.0 (Table 2's checkpoints).
defaults:
  - /grid_table2/preference@_here_
  - _self_
run:
  dir: results/grid_sensitivity/slope1_tmax1.0_eta0.0
  inherit:
  - results/grid_table2/preference
  - results/grid/task
fusion:
  slope: 1.0
  t_max: 1.0
  eta: 0.0
evaluate:
  methods:
  - dynamic
  - static
  seeds: 3
  episodes: 100
