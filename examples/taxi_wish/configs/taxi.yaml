# Taxi with a wish the DQN does not satisfy: keep out of the middle row (its shortest routes cross the map there).
# Run from the repository root (PYTHONPATH=examples makes the package `taxi_wish` importable):
#   PYTHONPATH=examples python recipes/quickstart.py --config-dir examples/taxi_wish/configs --config-name taxi
# Everything about the environment is in taxi_wish/registration.py; this file sets only the pipeline's scale.
defaults:
  - /pipeline_schema
  - /_hydra
  - _self_
run:
  dir: runs/taxi
env:
  registration:
    _target_: taxi_wish.taxi
    max_steps: 100
  num_envs: 8
task:
  total_frames: 60000
  frames_per_batch: 400
  episodes_per_batch: 8
  gamma: 0.99
  hidden: [128, 128]
  learning_starts: 1000
  updates_per_frame: 0.5
  eps_anneal_frames: 30000
  eps_end: 0.05
  eval_every: 10
  eval_episodes: 8
intent:
  mode: off_middle_row       # the registration's wish: −1 per step in row 2
  episodes: all              # every stored episode (their number depends on how fast the DQN learns)
  updates: 1500
morl:
  updates: 3000
evaluate:
  methods: [dqn, rudder, morl, static, dynamic]
  seeds: 10
  episodes: 16
  num_envs: 8
