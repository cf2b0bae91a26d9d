# η sweep, preference mode, η = 2.
defaults: ../highway_table4/preference.yaml
run:
  dir: results/highway_eta/preference_eta2
  inherit:
  - results/highway_table4/preference
  - results/highway/task
fusion:
  eta: 2.0
evaluate:
  methods:
  - dynamic
