# The table folders of results/, in training order: task policies first, then the tables that inherit them.
# `python recipes/reproduce.py` evaluates them all from the committed checkpoints; `--train` trains what is missing.
tables:
  - grid
  - grid_table2
  - grid_static_tmin
  - grid_sensitivity
  - highway
  - highway_table4
  - highway_conflict
  - highway_binary
  - highway_eta
  - highway_tmax
  - highway_alpha
  - highway_scale
  - pong
  - pong_table5
  - pong_binary
# Configured but not trained yet: not part of a plain run; train one with `recipes/reproduce.py --only F --train`,
# then move it up to `tables`.
pending: []
