# η sweep, mixed mode, η = 2.
# 2-core scale: 2 seeds × 4 episodes.
# T_max = 5 (the paper's), as evaluated; Table 4 itself uses the tuned T_max = 1.
defaults:
  - /highway_table4/mixed@_here_
  - _self_
run:
  dir: results/highway_eta/mixed_eta2
  inherit:
  - results/highway_table4/mixed
  - results/highway/task
fusion:
  eta: 2.0
  t_max: 5.0
evaluate:
  methods:
  - dynamic
  seeds: 2
  episodes: 4
