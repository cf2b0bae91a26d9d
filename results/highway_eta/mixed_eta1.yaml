# η sweep, mixed mode, η = 1.
defaults: ../highway_table4/mixed.yaml
run:
  dir: results/highway_eta/mixed_eta1
  inherit:
  - results/highway_table4/mixed
  - results/highway/task
fusion:
  eta: 1.0
evaluate:
  methods:
  - dynamic
