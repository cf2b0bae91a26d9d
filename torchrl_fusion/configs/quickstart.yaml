# The quickstart: the whole pipeline on the 2D navigation grid at a small scale (≈ 2 minutes on 2 cores).
# Differences from the grid's defaults (env/grid.yaml), and why:
# - coordinates instead of pixels, an MLP task network and the agent's cell one-hot as the intent
#   model's state features (no VAE): minutes instead of hours on a CPU;
# - random starts: the stored episodes then cover the grid, so the intent model sees the desired
#   region often enough to learn it from a few hundred scored episodes;
# - temperatures relative to the measured action-value spreads (task Q ≈ 0.08, intent Q' ≈ 0.3 over
#   actions; see results.json) instead of Table 2's absolute T_φ = 0.4, T_min = 1, T_max = 10, under which
#   both policies are near-uniform and the fusion just follows the task.
defaults:
  - pipeline_schema
  - _hydra
  - env: grid
  - _self_
run:
  dir: runs/quickstart
env:
  registration:
    observation: coordinates
    start: null
    target: [0, 9]
task:
  total_frames: 24000
  eps_anneal_frames: 12000
  eval_every: 50
intent:
  episodes: 1500
  features: cell_onehot
  updates: 3000
morl:
  updates: 3000
evaluate:
  methods: [dqn, rudder, morl, static, dynamic]
  seeds: 3
  episodes: 64
