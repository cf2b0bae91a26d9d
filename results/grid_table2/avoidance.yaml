# Table 2, avoidance mode: an intent model and a MORL baseline trained on the shared task run's trajectories.
defaults:
  - /grid/task@_here_
  - _self_
run:
  dir: results/grid_table2/avoidance
  inherit: [results/grid/task]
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
