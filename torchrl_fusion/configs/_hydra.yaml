# Hydra's own settings for the @hydra.main recipes: nothing written by hydra, the working directory unchanged
# (every stage writes its config, checkpoints and logs to run.dir itself, after validating the config).
# A multirun (-m) needs one run.dir per job, e.g. 'run.dir=runs/sweep_${fusion.t_max}'; hydra keeps only the
# sweep's multirun.yaml under multirun/.
defaults:
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none
hydra:
  run:
    dir: .
  sweep:
    dir: multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  output_subdir: null
  job:
    chdir: false
