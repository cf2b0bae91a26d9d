# Binary feedback: an episode is labelled 1 when ≥ 25 % of its steps are in the preferred lane, else 0.
# 2-core scale: 3 seeds × 8 episodes.
# T_max = 5 (the paper's), as evaluated; Table 4 itself uses the tuned T_max = 1.
defaults:
  - /highway_table4/preference@_here_
  - _self_
run:
  dir: results/highway_binary/preference
  inherit:
  - results/highway/task
intent:
  feedback: binary
evaluate:
  methods:
  - dqn
  - dynamic
  seeds: 3
  columns:
  - desired_lane_percent
  - hits
  - score
  episodes: 8
fusion:
  t_max: 5.0
