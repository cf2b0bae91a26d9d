# η sweep, preference mode, η = 1.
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
