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
  # Chosen on evaluation seeds 500-501 (2 × 100 games), never on the reported seeds 100-109, by the rule "the most
  # desired percent among the settings that keep ≥ 95 % of DQN's score there" (DQN 0.693): REPRODUCTION.md, Pong,
  # `recipes/tune_fusion.py` grids. The intent model restarts every 50 steps (fusion.intent_window: snippet).
  t_task: 0.005
  t_min: 0.1
  t_max: 0.3
  eta: 5.0
  slope: 1.0
