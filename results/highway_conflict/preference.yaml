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
  # One change from the paper, for the speed part of the wish (REPRODUCTION.md, Conflict): the continuous loss weighs
  # 1 instead of 0.1, so that the −1 per speeding step is credited to the FASTER that causes it, not only to the
  # states where it shows. Chosen on the stored episodes (Q′ gaps, recipes/inspect_intent.py) and on tuning seeds
  # 500–501, never on the reported seeds. (The ego speed as an extra input, intent.features=observation_speed, was
  # measured beside it and is not needed: the LSTM tracks the speed from its own FASTER / SLOWER history.)
  loss:
    _target_: torchrl_fusion.objectives.RUDDERLoss
    continuous_weight: 1.0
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
