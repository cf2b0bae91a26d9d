# CartPole with a wish of the user's own: keep the cart on the left half of the track (x < 0) while balancing.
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
    left_of: 0.0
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
  mode: left                 # the registration's wish: +1 per step with the cart left of x = 0
  episodes: 400
  updates: 2000
morl:
  updates: 3000
fusion:
  # Not tuned in the environment: T_φ ≈ half the task Q spread over actions, T_max ≈ twice the intent Q' spread,
  # T_min = T_φ (the README's rule of thumb); the spreads are printed by the evaluation.
  t_task: 0.5
  t_min: 0.5
  t_max: 2.0
  eta: 0.0
evaluate:
  methods: [dqn, rudder, morl, static, dynamic]
  seeds: 3
  episodes: 32
  num_envs: 8
