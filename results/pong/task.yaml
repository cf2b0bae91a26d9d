# The Pong task policy shared by the Pong tables: pong.yaml's DQN (MLP 256-512-512 on the 7 state values).
defaults: pong
run:
  dir: results/pong/task
