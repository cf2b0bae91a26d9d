# CartPole with a wish of the user's own: keep the cart on the right half of the track (x > 0) while balancing.
# Run from the repository root (PYTHONPATH=examples makes the package `cartpole_wish` importable):
#   PYTHONPATH=examples python recipes/quickstart.py --config-dir examples/cartpole_wish/configs --config-name cartpole
# Everything about the environment is in cartpole_wish/registration.py; this file sets only the pipeline's scale.
defaults:
  - /pipeline_schema
  - /_hydra
  - _self_
run:
  dir: runs/cartpole
env:
  registration:
    _target_: cartpole_wish.cartpole
    max_steps: 200           # CartPole-v1 truncated at 200 steps (CartPole-v0's limit): shorter episodes to score
    right_of: 0.0
  num_envs: 8
task:
  total_frames: 40000
  frames_per_batch: 400
  episodes_per_batch: 8
  gamma: 0.99
  hidden: [128, 128]
  learning_starts: 1000
  eps_anneal_frames: 15000
  eps_end: 0.05
  eval_every: 20
  eval_episodes: 8
intent:
  mode: right                # the registration's wish: +1 per step with the cart right of x = 0
  episodes: 400
  updates: 2000
morl:
  updates: 3000
# fusion: nothing set — every setting is calibrated from the stored, scored episodes at evaluation time (the
# default, fusion.calibrate=true; see run.dir/calibration.json). docs/own_environment.md's CartPole section compares it with the
# temperatures an earlier version set by hand from the stored action-value spreads.
evaluate:
  methods: [dqn, rudder, morl, static, dynamic]
  seeds: 10
  episodes: 32
  num_envs: 8
