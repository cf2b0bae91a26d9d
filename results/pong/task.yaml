# The Pong task policy shared by the Pong tables: pong.yaml's DQN (MLP 256-512-512 on the 7 state values).
defaults: pong
run:
  dir: results/pong/task
task:
  # 2-core scale: 120k frames (pong.yaml: 200k), ε annealed over the first half.
  total_frames: 120000
  eps_anneal_frames: 60000
