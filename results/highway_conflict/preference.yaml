# The conflict experiment: the user prefers lane 2 and no speed above 25 m/s (−1 per step faster).
# 2-core scale: 3 seeds × 8 episodes.
# T_max = 5 (the paper's), as evaluated; Table 4 itself uses the tuned T_max = 1.5.
defaults:
  - /highway_table4/preference@_here_
  - _self_
run:
  dir: results/highway_conflict/preference
  inherit:
  - results/highway/task
intent:
  wish:                      # lane 2 (+1 per step) and −1 per step above 25 m/s
  - {signal: in_desired, weight: 1.0}
  - {signal: speed, above: 25.0, weight: -1.0}
evaluate:
  methods:
  - dqn
  - dynamic
  seeds: 3
  columns:
  - desired_lane_percent
  - speed_violations_percent
  - hits
  - score
  episodes: 8
fusion:
  t_max: 5.0
