# The table folders of results/, in training order: task policies first, then the tables that inherit them.
# `python recipes/reproduce.py` evaluates them all from the committed checkpoints; `reproduce.train=true` trains what is missing.
tables:
  - grid
  - grid_table2
  - grid_static_tmin
  - grid_sensitivity
  # Table 2 on pixels (40×40 frames, the CNN DQN, the VAE's latents as intent features); its storage is not committed
  # (≈ 300 MB): evaluation needs only the checkpoints, training again `reproduce.regenerate_trajectories=true` first.
  - grid_pixels
  - highway
  - highway_table4
  - highway_conflict
  - highway_binary
  - highway_eta
  - highway_tmax
  - highway_alpha
  # Every Highway main row at 10 seeds × 30 episodes (evaluation only), hand-tuned and calibrated: 10.4 h of unit time
  # (≈ 5–6 h of wall time on 2 cores with `backend.name=ray backend.threads=1 env.num_workers=1`, one run per call).
  - highway_scale
  - pong
  - pong_table5
  - pong_binary
# Configured but not trained or not evaluated yet: not part of a plain run; run one with `recipes/reproduce.py 'reproduce.only=[F]' [reproduce.train=true]`,
# then move it up to `tables`.
pending: []
