run:
  dir: results/pong_table5/preference
  logger: csv
  inherit:
  - results/pong/task
  threads: null
env:
  registration:
    _target_: torchrl_fusion.envs.registrations.pong
    max_steps: 1000
  num_envs: 8
  num_workers: 1
task:
  seed: 0
  resume: true
  total_frames: 300000
  frames_per_batch: 400
  episodes_per_batch: 8
  gamma: 0.99
  lr: 0.001
  batch_size: 128
  updates_per_frame: 0.25
  learning_starts: 2000
  buffer_size: 100000
  target_update_interval: 200
  eps_init: 1.0
  eps_end: 0.1
  eps_anneal_frames: 100000
  grad_clip: 10.0
  shaping:
    _target_: torchrl_fusion.transforms.RewardShaping
    term:
      _target_: torchrl_fusion.envs.pong.paddle_return_bonus
      _partial_: true
    scale: 0.1
  hidden:
  - 256
  - 512
  - 512
  network: null
  eval_every: 20
  eval_episodes: 8
  storage_steps: 1000000
  policy: null
  policy_sha256: null
  episodes: null
vae:
  updates: 2000
  batch_size: 128
  lr: 0.001
  weight_decay: 1.0e-06
  grad_clip: 10.0
intent:
  seed: 0
  episodes: 1472
  mode: preference
  wish: null
  feedback: graded
  pairs: null
  snippet_length: 50
  features: observation
  score_file: null
  pair_file: null
  noise: null
  active: null
  holdout: null
  hidden_size: 64
  updates: 3000
  batch_size: 64
  lr: 0.001
  weight_decay: 1.0e-08
  grad_clip: null
  resume: true
  checkpoint_every: 500
  loss:
    _target_: torchrl_fusion.objectives.RUDDERLoss
    continuous_weight: 1.0
morl:
  seed: 0
  alpha: 0.5
  updates: 6000
  batch_size: 128
  lr: 0.001
fusion:
  calibrate: true
  calibration:
    task_entropy: 0.5
    intent_decides: 0.5
    task_decides: 0.75
    slope_factor: 0.3
    eta_rule: zero
    select: predicted
    retention_budget: 0.95
    fitted_updates: 3000
    prediction_gamma: null
    retention_estimator: joint
    prediction_fits: 3
    prediction_horizon: null
    adherence_estimator: fitted
  t_task: 0.005
  t_min: 0.1
  t_max: 0.5
  eta: 5.0
  slope: 1.0
  static_temperature: null
  operator: geometric
  intent_window: snippet
  intent_values: auto
  continuation_updates: 3000
  budget: null
  budget_floor: null
evaluate:
  methods:
  - dqn
  - rudder
  - morl
  - dynamic
  columns: null
  seeds: 10
  episodes: 300
  num_envs: 100
  seed: 100
  replays: false
label:
  host: 127.0.0.1
  port: 8000
  allowed_hosts: null
  episodes: null
  score_min: 0.0
  score_max: 1.0
  max_frames: 300
  order: draw
  refit_every: 10
backend:
  name: local
  address: null
  num_cpus: null
  max_retries: 3
  threads: null
