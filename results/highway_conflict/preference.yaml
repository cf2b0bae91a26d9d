# The conflict experiment: the user prefers lane 2 and no speed above 25 m/s (−1 per step faster).
# 2-core scale: 3 seeds × 8 episodes.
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
