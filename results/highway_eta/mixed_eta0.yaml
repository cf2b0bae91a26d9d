# η sweep, mixed mode, η = 0.
defaults: ../highway_table4/mixed.yaml
run:
  dir: results/highway_eta/mixed_eta0
  inherit:
  - results/highway_table4/mixed
  - results/highway/task
fusion:
  eta: 0.0
evaluate:
  methods:
  - dynamic
