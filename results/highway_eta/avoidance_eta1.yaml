# η sweep, avoidance mode, η = 1.
defaults: ../highway_table4/avoidance.yaml
run:
  dir: results/highway_eta/avoidance_eta1
  inherit:
  - results/highway_table4/avoidance
  - results/highway/task
fusion:
  eta: 1.0
evaluate:
  methods:
  - dynamic
