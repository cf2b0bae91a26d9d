# Table 2 on pixels, avoidance mode: an intent model (on the VAE's latents) and a MORL baseline trained on the
# shared pixel task run's trajectories; evaluated as results/grid_table2/avoidance.yaml.
defaults:
  - /grid_pixels/task@_here_
  - _self_
run:
  dir: results/grid_pixels/avoidance
  inherit: [results/grid_pixels/task]
env:
  # Evaluated from random starts anywhere (the task run's distribution): from the first rows the DQN's path
  # never crosses the undesired region, which leaves nothing to avoid.
  registration: {start: null}
intent:
  mode: avoidance
evaluate:
  seeds: 10
  episodes: 300
  columns: [desired_visits, undesired_visits, desired_reached, score]
