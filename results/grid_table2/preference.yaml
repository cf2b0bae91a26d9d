# Table 2, preference mode: an intent model and a MORL baseline trained on the shared task run's trajectories.
defaults:
  - /grid/task@_here_
  - _self_
run:
  dir: results/grid_table2/preference
  inherit: [results/grid/task]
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
