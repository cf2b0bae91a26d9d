# Table 5: the user prefers the paddle in the centre band (16 < y ≤ 31); 50-step snippets, graded feedback.
defaults:
  - /pong/task@_here_
  - _self_
run:
  dir: results/pong_table5/preference
  inherit:
  - results/pong/task
intent:
  mode: preference
  episodes: 1600             # one 50-step snippet from each of 1,600 of the 1,624 stored episodes (the paper: 2,000)
evaluate:
  methods:
  - dqn
  - rudder
  - morl
  - dynamic
  seeds: 10                  # the paper's 10 × 300; Pong is a batched torch env, so 100 sub-envs cost little more than 8
  episodes: 300
  num_envs: 100
fusion:
  # Tuned on evaluation seeds 500-501 (2 × 100 games), not on the reported seeds 100-109 (REPRODUCTION.md, Pong):
  # the task Q spread is ≈ 0.013 and the intent Q' spread ≈ 1.5, so T_φ = 0.005 (env/pong.yaml: Highway's 0.6 makes
  # the task policy uniform); η = 10 keeps the intent sharp until the episode has gathered g = 10.
  t_task: 0.005
  t_min: 0.3
  t_max: 5.0
  eta: 10.0
  slope: 1.0
