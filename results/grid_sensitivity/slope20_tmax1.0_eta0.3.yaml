# Dynamic fusion, preference mode, slope 20, T_max 1.0, η 0.3 (Table 2's checkpoints).
defaults:
  - /grid_table2/preference@_here_
  - _self_
run:
  dir: results/grid_sensitivity/slope20_tmax1.0_eta0.3
  inherit:
  - results/grid_table2/preference
  - results/grid/task
fusion:
  slope: 20.0
  t_max: 1.0
  eta: 0.3
evaluate:
  methods:
  - dynamic
  - static
  seeds: 3
  episodes: 100
