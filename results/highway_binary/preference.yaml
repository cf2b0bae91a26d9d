# Binary feedback: an episode is labelled 1 when ≥ 25 % of its steps are in the preferred lane, else 0.
# 10 seeds × 10 episodes: 100 per method (300 per method needs ≈ 40 min on 2 cores). RUDDER (the binary intent
# model alone) is the baseline gap closed is measured against.
defaults:
  - /highway_table4/preference@_here_
  - _self_
env:
  num_workers: 1   # one process per unit: the Ray backend runs two units at once on 2 cores (README, Ray backend)
run:
  dir: results/highway_binary/preference
  inherit:
  - results/highway/task
intent:
  feedback: binary
evaluate:
  methods:
  - dqn
  - rudder
  - dynamic
  seeds: 10
  columns:
  - desired_lane_percent
  - hits
  - score
  episodes: 10
fusion:
  # The binary model's Q' is a probability (spread 0.13-0.25 over actions against the graded model's 0.6-1.5), so
  # Table 4's T_max = 1.5 (and the paper's 5) leave it almost no say. Chosen on evaluation seeds 500-501 (2 × 30
  # episodes, never a reported seed; REPRODUCTION.md, Highway): T_max 0.3 and 1.0 kept the same score there
  # (30.0 / 30.3, DQN 34.4: neither kept 95 %), and 0.3 followed the wish far more (44 % / 28 % of steps in lane 2,
  # DQN 16.5 %). T_min does not matter at η = 0 (0.05 and 0.1 gave the same episodes).
  t_min: 0.1
  t_max: 0.3
