# MORL with α = 0.7, preference mode (α = 0.5 is Table 4's baseline).
# 2-core scale: 2 seeds × 4 episodes.
defaults:
  - /highway_table4/preference@_here_
  - _self_
run:
  dir: results/highway_alpha/preference_alpha0.7
  inherit:
  - results/highway_table4/preference
  - results/highway/task
morl:
  alpha: 0.7
evaluate:
  methods:
  - morl
  seeds: 2
  episodes: 4
