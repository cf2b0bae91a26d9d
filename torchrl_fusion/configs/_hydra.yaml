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
  # --help: what the sections mean, then the composed config (every default; the schema's checks and comments are
  # in torchrl_fusion/pipeline/config/).
  help:
    app_name: torchrl_fusion
    header: |
      ${hydra.help.app_name}: one stage of dynamic policy fusion (python recipes/<stage>.py [--config-name NAME]
      [section.key=value ...]). Every stage reads and writes run.dir; give a run's stages the same settings.
    template: |
      ${hydra.help.header}
      == Sections ==
        run       the run directory, the logger (csv | tensorboard | wandb), inherited runs, torch threads
        env       the environment: env.registration (a _target_ returning an EnvRegistration), sub-envs, workers
        task      the task DQN (or task.policy / task.episodes: a policy and its episodes trained elsewhere)
        vae       the pixel featuriser (intent.features=vae)
        intent    the user's wish (intent.mode or intent.wish), the feedback (graded | binary | pairwise), the
                  scored episodes, the RUDDER intent model
        morl      the MORL baseline (a DQN on the intent-relabelled reward)
        fusion    T_φ, T_min, T_max, η, m (null: calibrated from the stored episodes), the operator, calibration
        backend   where evaluation units run (local | ray)
        evaluate  methods, seeds, episodes per seed, the table's columns
        label     the labelling app (recipes/label.py)

      == Configuration groups (group=option) ==
      $APP_CONFIG_GROUPS

      == Config (override anything: section.key=value; an unknown key names the nearest ones) ==
      $CONFIG
      ${hydra.help.footer}
