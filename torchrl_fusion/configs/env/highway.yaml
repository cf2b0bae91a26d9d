# @package _global_
# Highway (highway-fast-v0). Table 4's caption: T_φ = 0.6, T_max = 5, T_min = 0.3, η = 0.
# ~40 simulator steps/s per process: the paper's 10 seeds × 300 episodes is days on 2 cores — scale down.
run:
  dir: runs/highway
env:
  registration:
    _target_: torchrl_fusion.envs.registrations.highway
    config: null             # overrides of HIGHWAY_CONFIG, e.g. {duration: 20}
  num_envs: 2
  num_workers: 2             # two collector workers (MultiSyncCollector): ×2.08 on 2 cores; ParallelEnv gains nothing
task:
  total_frames: 20000
  frames_per_batch: 100
  episodes_per_batch: 2
  gamma: 0.9
  learning_starts: 500
  eps_anneal_frames: 10000
  eval_every: 20
  eval_episodes: 4
intent:
  mode: preference
  features: observation
  episodes: 2000
  # The RUDDER loss levels off (main loss ≈ 0.15) from ≈ 5,000 updates; at the default 3,000 it is still ≈ 0.6 and
  # the intent model does not yet tell the steps before a crash from the others (REPRODUCTION.md, Highway).
  updates: 12000
morl:
  updates: 6000
# fusion: calibrated from the stored episodes (the default). The paper's Highway values, for fusion.calibrate=false
# with explicit settings: T_φ 0.6, T_min 0.3, T_max 5, η 0, m 1.
evaluate:
  methods: [dqn, rudder, morl, dynamic]
  seeds: 10
  episodes: 300
  num_envs: 2
