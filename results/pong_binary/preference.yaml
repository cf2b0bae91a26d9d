# Binary feedback: a snippet is labelled 1 when ≥ 25 % of its steps are in the centre band, else 0.
defaults:
  - /pong_table5/preference@_here_
  - _self_
run:
  dir: results/pong_binary/preference
  inherit:
  - results/pong/task
intent:
  feedback: binary
evaluate:
  methods:   # RUDDER (the binary intent model alone) is the adherence baseline that gap closed is measured against
  - dqn
  - rudder
  - dynamic
fusion:
  # The binary model's Q' is a probability (spread ≈ 0.02 over actions within a 50-step window, against ≈ 0.5
  # graded), so it has its own temperatures, chosen as Table 5's were (seeds 500-501, the most desired percent
  # among the settings that keep ≥ 95 % of DQN's score; REPRODUCTION.md, Pong), with Table 5's continuous-loss
  # weight of 1 (inherited).
  t_task: 0.005
  t_min: 0.005
  t_max: 0.02
  eta: 1.0
  slope: 1.0
