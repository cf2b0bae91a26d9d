# CliffWalking with a wish the DQN does not satisfy: keep away from the cliff's edge (its shortest path runs along it).
# Run from the repository root (PYTHONPATH=examples makes the package `cliffwalking_wish` importable):
#   PYTHONPATH=examples python recipes/quickstart.py --config-dir examples/cliffwalking_wish/configs --config-name cliffwalking
# Everything about the environment is in cliffwalking_wish/registration.py; this file sets only the pipeline's scale.
defaults:
  - /pipeline_schema
  - /_hydra
  - _self_
run:
  dir: runs/cliffwalking
env:
  registration:
    _target_: cliffwalking_wish.cliffwalking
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
  mode: away_from_edge       # the registration's wish: −1 per step right above the cliff
  episodes: all              # every stored episode (their number depends on how fast the DQN learns)
  updates: 1500
morl:
  updates: 3000
evaluate:
  methods: [dqn, rudder, morl, static, dynamic]
  seeds: 10
  episodes: 16
  num_envs: 8
