title: '2D navigation: sensitivity of dynamic fusion to the sigmoid slope m, T_max and η (preference mode)'
description: 'Not in the paper: how the grid''s tuned setting (m = 10, T_max = 0.5, η = 0; T_φ = T_min = 0.05) was chosen,
  and how sensitive the target (visit the checkpoint in ≥ 90 % of episodes, reach the target in ≥ 99 %) is to each setting.
  Static fusion (T_ψ = T_max / 2) beside it. Table 2''s preference checkpoints, 3 seeds × 100 episodes.'
runs:
# One run per point of a hydra sweep (multirun syntax, expanded by hydra's BasicSweeper), each evaluated on Table 2's
# preference checkpoints.
- sweep: ["fusion.slope=1,10,20", "fusion.t_max=0.25,0.5,1.0", "fusion.eta=0.0,0.3"]
  name: slope{fusion_slope}_tmax{fusion_t_max}_eta{fusion_eta}
  label: slope m = {fusion_slope}, T_max = {fusion_t_max}, η = {fusion_eta}
  base: ../grid_table2/preference.yaml
  overrides: ["evaluate.methods=[dynamic,static]", "evaluate.seeds=3", "evaluate.episodes=100"]
