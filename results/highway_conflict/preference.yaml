# The conflict experiment: the user prefers lane 2 and no speed above 25 m/s (−1 per step faster).
# 2-core scale: 3 seeds × 8 episodes.
# T_max = 5 (the paper's), as evaluated; Table 4 itself uses the tuned T_max = 1.
defaults: ../highway_table4/preference.yaml
run:
  dir: results/highway_conflict/preference
  inherit:
  - results/highway/task
intent:
  speed_limit: 25.0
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
