# Binary feedback: an episode is labelled 1 when ≥ 25 % of its steps are in the preferred lane, else 0.
# 10 seeds × 10 episodes: 100 per method. RUDDER (the binary intent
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
  # The binary model's Q' is a probability (a smaller spread over actions than the graded model's), so Table 4's
  # temperatures leave it less say. T_max chosen on tuning seeds 500-501 (2 × 10 episodes, never a reported seed) from
  # 0.3 / 1 / 1.5 / 2.5 by Table 4's rule, the most adherence among the values that keep ≥ 95 % of DQN's score there
  # (DQN 33.5). With the 12,000-update intent model 0.3 kept it and adhered most: 46.6 % of steps in lane 2 (DQN's
  # 23.1 %), score 36.4; 1.5: 27.0 %, 32.9; 1 and 2.5 fell below (29.6, 31.5). (With the 3,000-update model only 1.5
  # kept it.) T_min does not matter at η = 0.
  t_min: 0.1
  t_max: 0.3
