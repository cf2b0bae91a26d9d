# @package _global_
# 2D navigation. Values follow the paper where it gives them (appendix tables, Table 2's caption): the schema's
# defaults are the grid's, so this file names the environment only.
run:
  dir: runs/grid
env:
  registration:
    _target_: torchrl_fusion.envs.registrations.grid
    observation: coordinates   # "pixels" for the paper's 40×40 frames (CNN + VAE: intent.features=vae)
    grid_size: 10
    start: [0, 0]              # a cell, {x_min, x_max, y_min, y_max} (a random cell of it), or null (anywhere)
    target: [0, 9]
    max_steps: 20
  num_envs: 8
  num_workers: 1
