# η sweep, preference mode, η = 0.
defaults: ../highway_table4/preference.yaml
run:
  dir: results/highway_eta/preference_eta0
  inherit:
  - results/highway_table4/preference
  - results/highway/task
fusion:
  eta: 0.0
evaluate:
  methods:
  - dynamic
