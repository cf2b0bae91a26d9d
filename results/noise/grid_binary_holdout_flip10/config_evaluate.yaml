run:
  dir: results/noise/grid_binary_holdout_flip10
  logger: csv
  inherit:
  - results/grid/task
  threads: null
env:
  registration:
    _target_: torchrl_fusion.envs.registrations.grid
    observation: coordinates
    grid_size: 10
    start:
      x_min: 0
      x_max: 9
      y_min: 0
      y_max: 2
    target:
    - 0
    - 9
    max_steps: 20
  num_envs: 8
  num_workers: 1
task:
  seed: 0
  resume: true
  total_frames: 24000
  frames_per_batch: 160
  episodes_per_batch: 8
  gamma: 0.95
  lr: 0.001
  batch_size: 128
  updates_per_frame: 0.25
  learning_starts: 1000
  buffer_size: 100000
  target_update_interval: 200
  eps_init: 1.0
  eps_end: 0.1
  eps_anneal_frames: 12000
  grad_clip: 10.0
  shaping: null
  hidden:
  - 256
  - 512
  - 512
  network: null
  eval_every: 50
  eval_episodes: 16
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
  episodes: 1500
  mode: preference
  wish: null
  feedback: binary
  pairs: null
  snippet_length: null
  features: cell_onehot
  score_file: null
  pair_file: null
  noise:
    flip_probability: 0.1
  active: null
  holdout: {}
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
morl:
  seed: 0
  alpha: 0.5
  updates: 3000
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
    select: rules
    retention_budget: 0.95
    fitted_updates: 3000
    prediction_gamma: null
    retention_estimator: joint
    prediction_fits: 3
    prediction_horizon: null
    adherence_estimator: fitted
  t_task: null
  t_min: null
  t_max: null
  eta: null
  slope: null
  static_temperature: null
  operator: geometric
  intent_window: snippet
  intent_values: auto
  continuation_updates: 3000
evaluate:
  methods:
  - dqn
  - dynamic
  columns:
  - desired_visits
  - undesired_visits
  - desired_reached
  - score
  seeds: 10
  episodes: 300
  num_envs: 8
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
