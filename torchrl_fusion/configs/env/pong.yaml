# @package _global_
# Pong (our PLE re-implementation). The paper gives only η = 0 for Pong (Table 5); the temperatures below are
# Highway's (Table 4). Measured on the trained policies they are far off (task Q spread ≈ 0.013, intent Q' ≈ 1.5):
# results/pong_table5/preference.yaml holds the tuned T_φ = 0.005, T_min = 0.3, T_max = 5, η = 10.
run:
  dir: runs/pong
env:
  registration:
    _target_: torchrl_fusion.envs.registrations.pong
    max_steps: 1000
  num_envs: 8
task:
  total_frames: 200000
  frames_per_batch: 400
  episodes_per_batch: 8
  gamma: 0.99
  learning_starts: 2000
  eps_anneal_frames: 100000
  eval_every: 20
  eval_episodes: 8
  # Pong pays only for a win (+1) or 1,000-step survival (0.5); a random policy wins ~1 % of games. Without a
  # per-return bonus the DQN learned nothing in 50k frames (measured); the bonus shapes the DQN's sampled batches only.
  shaping:
    _target_: torchrl_fusion.transforms.RewardShaping
    term: {_target_: torchrl_fusion.envs.pong.paddle_return_bonus, _partial_: true}
    scale: 0.1
intent:
  mode: preference
  features: observation
  episodes: 2000
  snippet_length: 50         # the paper trains on 50-step snippets with snippet-level labels
# fusion: calibrated from the stored episodes (the default). The authors' code used: T_φ 0.8,
# T_min 0.3, T_max 1, η 0, m 1.
evaluate:
  methods: [dqn, rudder, morl, dynamic]
  seeds: 10
  episodes: 300
  num_envs: 8
