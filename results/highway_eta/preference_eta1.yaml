# η sweep, preference mode, η = 1.
# 2-core scale: 2 seeds × 4 episodes.
defaults: ../highway_table4/preference.yaml
run:
  dir: results/highway_eta/preference_eta1
  inherit:
  - results/highway_table4/preference
  - results/highway/task
fusion:
  eta: 1.0
evaluate:
  methods:
  - dynamic
  seeds: 2
  episodes: 4
