# The 2D-navigation task policy on the paper's observation: 40×40 grayscale frames, the paper's DQN CNN (GridCNN),
# and the VAE (latent 16, the paper's encoder/decoder) pretrained on the task run's stored frames, whose latent mean
# is the intent model's state feature. Everything else as results/grid/task (random starts, 24k frames): the two
# tables differ in the observation only.
defaults:
  - /grid/task@_here_
  - _self_
run:
  dir: results/grid_pixels/task
env:
  registration: {observation: pixels}
intent:
  features: vae
