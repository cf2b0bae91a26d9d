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
fusion:
  # Not tuned in the environment: from the action-value spreads over actions on the last 200 *stored* training
  # episodes (task Q 0.66, intent Q' 0.073; no env step, no evaluation seed): T_φ ≈ 0.45 × the task spread,
  # T_min ≈ 0.5 × and T_max ≈ 2 × the intent spread, slope ≈ 1 / the intent spread (g is in units of Q').
  t_task: 0.3
  t_min: 0.04
  t_max: 0.15
  slope: 10.0
  eta: 0.0
evaluate:
  methods: [dqn, rudder, morl, static, dynamic]
  seeds: 5
  episodes: 32
  num_envs: 8
