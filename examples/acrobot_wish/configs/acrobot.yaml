# Acrobot with an action-derived wish of the user's own: swing up using the zero-torque action as often as possible.
# Run from the repository root (PYTHONPATH=examples makes the package `acrobot_wish` importable):
#   PYTHONPATH=examples python recipes/quickstart.py --config-dir examples/acrobot_wish/configs --config-name acrobot
# Everything about the environment is in acrobot_wish/registration.py; this file sets only the pipeline's scale.
defaults:
  - /pipeline_schema
  - /_hydra
  - _self_
run:
  dir: runs/acrobot
env:
  registration:
    _target_: acrobot_wish.acrobot
    max_steps: 500
  num_envs: 8
task:
  total_frames: 40000
  frames_per_batch: 400
  episodes_per_batch: 8
  gamma: 0.99
  hidden: [128, 128]
  learning_starts: 1000
  updates_per_frame: 0.5
  eps_anneal_frames: 15000
  eps_end: 0.05
  eval_every: 10
  eval_episodes: 8
intent:
  # An episode-level wish: the share of steps without torque (acrobot_wish.idle_share). Named "idle", so the
  # registration's idle_percent metric and its target for "idle" apply.
  wish: {_target_: torchrl_fusion.feedback.EpisodeScoreWish, score_fn: acrobot_wish.idle_share, name: idle}
  episodes: all              # every stored episode (their number depends on how fast the DQN learns)
  updates: 1500
morl:
  updates: 3000
evaluate:
  methods: [dqn, rudder, morl, static, dynamic]
  seeds: 10
  episodes: 16
  num_envs: 8
