# T_max sweep, mixed mode, T_max = 2.5 (below the paper's range: not in the paper).
# 2-core scale: 2 seeds × 4 episodes.
defaults:
  - /highway_table4/mixed@_here_
  - _self_
run:
  dir: results/highway_tmax/mixed_tmax2.5
  inherit:
  - results/highway_table4/mixed
  - results/highway/task
fusion:
  t_max: 2.5
evaluate:
  methods:
  - dynamic
  seeds: 2
  episodes: 4
