# 2D navigation. Values follow the paper where it gives them (appendix tables, Table 2's caption);
# every key can be overridden on the command line: section.key=value.
run:
  dir: runs/grid
  logger: csv                # csv | tensorboard | wandb (torchrl.record.loggers; the latter two when installed)
  inherit: []                # other run dirs whose checkpoints / trajectories this run reads when it has none

env:
  name: grid
  observation: coordinates   # "pixels" for the paper's 40×40 frames (CNN + VAE), "coordinates" for fast runs
  num_envs: 8
  num_workers: 1             # > 1: a MultiSyncCollector with this many worker processes
  grid: {grid_size: 10, start: [0, 0], target: [0, 9], max_steps: 20}

task:                        # DQN (torchrl DQNLoss, double DQN, hard target updates, ε-greedy)
  seed: 0
  resume: true               # started again in the same run.dir, continue from the latest checkpoint
  total_frames: 40000
  frames_per_batch: 160      # collector polling granularity
  episodes_per_batch: 8      # complete episodes per iteration, written to the trajectory storage
  gamma: 0.95
  lr: 0.001
  batch_size: 128
  updates_per_frame: 0.25
  learning_starts: 1000
  buffer_size: 100000
  target_update_interval: 200
  eps_init: 1.0
  eps_end: 0.1               # the paper's minimum ε
  eps_anneal_frames: 20000
  grad_clip: 10.0
  shaping: null              # {term: import path of a transition → tensor callable, scale: float}: added to the
                             # DQN's sampled rewards only (stored trajectories and scores keep the env reward)
  hidden: [256, 512, 512]
  eval_every: 25
  eval_episodes: 16
  storage_steps: 1000000

vae:                         # only for env.observation = pixels
  updates: 2000
  batch_size: 128
  lr: 0.001
  weight_decay: 0.000001
  grad_clip: 10.0

intent:                      # RUDDER on 2000 stored episodes scored by the simulated human
  seed: 0
  episodes: 2000
  mode: preference           # preference | avoidance | mixed
  feedback: graded           # graded | binary
  speed_limit: null          # Highway's conflict variant: also −1 per step faster than this
  snippet_length: null       # Pong: train on random snippets of this many steps
  features: observation      # observation | cell_onehot (grid: the agent's cell) | vae (grid pixels)
  score_file: null           # a real user's scores instead of the simulated human: CSV episode_id,score or JSON {"id": score}
  hidden_size: 64
  updates: 3000
  batch_size: 64
  lr: 0.001                  # the authors' code; the paper's table says 0.0001 with clipping 10
  weight_decay: 0.00000001
  grad_clip: null
  resume: true               # continue an interrupted run from checkpoints/intent_progress.pt
  checkpoint_every: 500
  loss: {target: torchrl_fusion.objectives.RUDDERLoss, delta: 3, main_weight: 1.0, continuous_weight: 0.1, lookahead_weight: 0.1}

morl:                        # α·r_env + (1−α)·r_h, a new DQN trained offline from the storage
  seed: 0
  alpha: 0.5
  updates: 6000
  batch_size: 128
  lr: 0.001

fusion:                      # Table 2's caption: T_φ = 0.4, T_min = 1, T_max = 10, η = 0
  t_task: 0.4
  t_min: 1.0
  t_max: 10.0
  eta: 0.0
  slope: 1.0
  static_temperature: null   # null: T_max / 2, the paper's best static setting
  operator: geometric
  operator_kwargs: {}

evaluate:
  methods: [dqn, rudder, morl, static, dynamic]
  columns: null              # the table's metrics; null: the paper's main-table columns (evaluation.METRICS)
  seeds: 10
  episodes: 300
  num_envs: 8
  seed: 100
