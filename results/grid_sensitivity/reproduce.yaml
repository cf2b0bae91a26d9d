title: '2D navigation: sensitivity of dynamic fusion to the sigmoid slope m, T_max and η (preference mode)'
description: 'Not in the paper: how the grid''s tuned setting (m = 10, T_max = 0.5, η = 0; T_φ = T_min = 0.05) was chosen,
  and how sensitive the target (visit the checkpoint in ≥ 90 % of episodes, reach the target in ≥ 99 %) is to each setting.
  Static fusion (T_ψ = T_max / 2) beside it. Table 2''s preference checkpoints, 3 seeds × 100 episodes.'
runs:
- name: slope1_tmax0.25_eta0.0
  label: slope m = 1, T_max = 0.25, η = 0.0
- name: slope1_tmax0.25_eta0.3
  label: slope m = 1, T_max = 0.25, η = 0.3
- name: slope1_tmax0.5_eta0.0
  label: slope m = 1, T_max = 0.5, η = 0.0
- name: slope1_tmax0.5_eta0.3
  label: slope m = 1, T_max = 0.5, η = 0.3
- name: slope1_tmax1.0_eta0.0
  label: slope m = 1, T_max = 1.0, η = 0.0
- name: slope1_tmax1.0_eta0.3
  label: slope m = 1, T_max = 1.0, η = 0.3
- name: slope10_tmax0.25_eta0.0
  label: slope m = 10, T_max = 0.25, η = 0.0
- name: slope10_tmax0.25_eta0.3
  label: slope m = 10, T_max = 0.25, η = 0.3
- name: slope10_tmax0.5_eta0.0
  label: slope m = 10, T_max = 0.5, η = 0.0
- name: slope10_tmax0.5_eta0.3
  label: slope m = 10, T_max = 0.5, η = 0.3
- name: slope10_tmax1.0_eta0.0
  label: slope m = 10, T_max = 1.0, η = 0.0
- name: slope10_tmax1.0_eta0.3
  label: slope m = 10, T_max = 1.0, η = 0.3
- name: slope20_tmax0.25_eta0.0
  label: slope m = 20, T_max = 0.25, η = 0.0
- name: slope20_tmax0.25_eta0.3
  label: slope m = 20, T_max = 0.25, η = 0.3
- name: slope20_tmax0.5_eta0.0
  label: slope m = 20, T_max = 0.5, η = 0.0
- name: slope20_tmax0.5_eta0.3
  label: slope m = 20, T_max = 0.5, η = 0.3
- name: slope20_tmax1.0_eta0.0
  label: slope m = 20, T_max = 1.0, η = 0.0
- name: slope20_tmax1.0_eta0.3
  label: slope m = 20, T_max = 1.0, η = 0.3
