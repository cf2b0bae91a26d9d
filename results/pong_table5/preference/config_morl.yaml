run:
  dir: results/pong_table5/preference
  logger: csv
  inherit:
  - results/pong/task
env:
  name: pong
  observation: observation
  num_envs: 8
  num_workers: 1
  grid:
    grid_size: 10
    start:
    - 0
    - 0
    target:
    - 0
    - 9
    max_steps: 20
  pong:
    max_steps: 1000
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
    term: torchrl_fusion.envs.pong.paddle_return_bonus
    scale: 0.1
  hidden:
  - 256
  - 512
  - 512
  eval_every: 20
  eval_episodes: 8
  storage_steps: 1000000
vae:
  updates: 2000
  batch_size: 128
  lr: 0.001
  weight_decay: 1.0e-06
  grad_clip: 10.0
intent:
  seed: 0
  episodes: 1600
  mode: preference
  feedback: graded
  speed_limit: null
  snippet_length: 50
  features: observation
  score_file: null
  hidden_size: 64
  updates: 3000
  batch_size: 64
  lr: 0.001
  weight_decay: 1.0e-08
  grad_clip: null
  resume: true
  checkpoint_every: 500
  loss:
    target: torchrl_fusion.objectives.RUDDERLoss
    delta: 3
    main_weight: 1.0
    continuous_weight: 0.1
    lookahead_weight: 0.1
morl:
  seed: 0
  alpha: 0.5
  updates: 6000
  batch_size: 128
  lr: 0.001
fusion:
  t_task: 0.6
  t_min: 0.3
  t_max: 5.0
  eta: 0.0
  slope: 1.0
  static_temperature: null
  operator: geometric
  operator_kwargs: {}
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
