# Table 5: the user prefers the paddle in the centre band (16 < y ≤ 31); 50-step snippets, graded feedback.
defaults: ../pong/task.yaml
run:
  dir: results/pong_table5/preference
  inherit:
  - results/pong/task
intent:
  mode: preference
evaluate:
  methods:
  - dqn
  - rudder
  - morl
  - dynamic
  seeds: 5
  episodes: 40
  num_envs: 8
