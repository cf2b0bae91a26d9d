# MORL with α = 0.3, avoidance mode (α = 0.5 is Table 4's baseline).
# 2-core scale: 2 seeds × 4 episodes.
defaults:
  - /highway_table4/avoidance@_here_
  - _self_
run:
  dir: results/highway_alpha/avoidance_alpha0.3
  inherit:
  - results/highway_table4/avoidance
  - results/highway/task
morl:
  alpha: 0.3
evaluate:
  methods:
  - morl
  seeds: 2
  episodes: 4
