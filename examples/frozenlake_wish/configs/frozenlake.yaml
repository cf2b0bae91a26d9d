# FrozenLake with a wish of the user's own among routes of the same length: keep to the lake's right shore.
# Run from the repository root (PYTHONPATH=examples makes the package `frozenlake_wish` importable):
#   PYTHONPATH=examples python recipes/quickstart.py --config-dir examples/frozenlake_wish/configs --config-name frozenlake
# Everything about the environment is in frozenlake_wish/registration.py; this file sets only the pipeline's scale.
defaults:
  - /pipeline_schema
  - /_hydra
  - _self_
run:
  dir: runs/frozenlake
env:
  registration:
    _target_: frozenlake_wish.frozenlake
    max_steps: 100
  num_envs: 8
task:
  total_frames: 30000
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
  # An episode-level wish: the share of steps in the rightmost column (frozenlake_wish.shore_share). Named
  # "right_shore", so the registration's shore_percent metric and its target for "right_shore" apply. (The
  # registration's per-step sum, intent.mode=right_shore, rates camping on the shore above reaching the goal.)
  wish: {_target_: torchrl_fusion.feedback.EpisodeScoreWish, score_fn: frozenlake_wish.shore_share, name: right_shore}
  episodes: all              # every stored episode (their number depends on how fast the DQN learns)
  updates: 1500
morl:
  updates: 3000
evaluate:
  methods: [dqn, rudder, morl, static, dynamic]
  seeds: 10
  episodes: 16
  num_envs: 8
