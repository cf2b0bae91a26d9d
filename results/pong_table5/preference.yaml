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
  episodes: 1472             # one 50-step snippet from each of the 1,472 stored episodes (the paper: 2,000)
  # One change from the paper (REPRODUCTION.md, Pong, step 4): the continuous loss weighs 1 instead of 0.1, so that
  # every prediction along a snippet tracks the score so far and the credit lands on the moves that bring the paddle
  # into the band. Chosen on tuning seeds 500-501 (and the stored-data Q′ gaps), never on the reported seeds.
  loss:
    _target_: torchrl_fusion.objectives.RUDDERLoss
    continuous_weight: 1.0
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
  # Chosen on tuning seeds 700-704 (5 × 300 games), never on the reported seeds 100-109, by the rule "the most desired
  # percent among the settings whose retention (per seed, over DQN's on that seed) has a 95 % interval at or above
  # 0.95": REPRODUCTION.md, Pong, "Hand settings at the larger tuning sample". T_φ, T_min and m from the earlier
  # grids on seeds 500-501. The intent model restarts every 50 steps (fusion.intent_window: snippet).
  t_task: 0.005
  t_min: 0.1
  t_max: 0.5
  eta: 5.0
  slope: 1.0
