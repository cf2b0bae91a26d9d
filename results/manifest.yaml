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
# Configured but not trained yet (see REPRODUCTION.md, Pong): not part of a plain run; train them with
# `recipes/reproduce.py --only pong pong_table5 pong_binary --train`, then move them up to `tables`.
pending:
  - pong
  - pong_table5
  - pong_binary
