# Table 2 on pixels, preference mode: an intent model (on the VAE's latents) and a MORL baseline trained on the
# shared pixel task run's trajectories; evaluated as results/grid_table2/preference.yaml.
defaults:
  - /grid_pixels/task@_here_
  - _self_
run:
  dir: results/grid_pixels/preference
  inherit: [results/grid_pixels/task]
env:
  # Evaluated from random starts in the first three rows (the paper's start (0, 0) among them), where the
  # desired checkpoint lies between start and target; the task run trained from random starts anywhere.
  registration: {start: {x_min: 0, x_max: 9, y_min: 0, y_max: 2}}
intent:
  mode: preference
evaluate:
  seeds: 10
  episodes: 300
  columns: [desired_visits, undesired_visits, desired_reached, score]
