# Dynamic fusion, preference mode, slope 10, T_max 0.25, η 0.0 (Table 2's checkpoints).
defaults:
  - /grid_table2/preference@_here_
  - _self_
run:
  dir: results/grid_sensitivity/slope10_tmax0.25_eta0.0
  inherit:
  - results/grid_table2/preference
  - results/grid/task
fusion:
  slope: 10.0
  t_max: 0.25
  eta: 0.0
evaluate:
  methods:
  - dynamic
  - static
  seeds: 3
  episodes: 100
