# Binary feedback: a snippet is labelled 1 when ≥ 25 % of its steps are in the centre band, else 0.
defaults:
  - /pong_table5/preference@_here_
  - _self_
run:
  dir: results/pong_binary/preference
  inherit:
  - results/pong/task
intent:
  feedback: binary
evaluate:
  methods:
  - dqn
  - dynamic
