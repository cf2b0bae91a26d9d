# recipes/tune_fusion.py: a run's dynamic fusion over a grid of settings, on tuning seeds that are never reported. Its
# own settings are the `tune` section; `backend` says where the points run; every other override (section.key=value,
# checked against the pipeline's schema as a stage recipe's are) is applied to every point.
defaults:
  - tune_schema
  - _hydra
  - env: grid
  - _self_
hydra:
  help:
    app_name: recipes/tune_fusion.py
    header: |
      ${hydra.help.app_name}: a run's dynamic fusion over a grid of settings, on tuning seeds that are never reported;
      one markdown row per grid point (and per baseline): every metric's mean over the seeds with its 95 % interval.
    template: |
      ${hydra.help.header}
      == Its settings ==
        tune.config=results/<table>/<run>.yaml   the run whose checkpoints are evaluated (nothing is written into its
                                          run directory but caches: calibration.json, the continuation values)
        tune.seed=500 tune.seeds=2        the tuning seeds tune.seed ... tune.seed + tune.seeds - 1, which must not
                                          overlap the run's own (reported) evaluate seeds
        tune.episodes=100                 episodes per seed
        'tune.grid={fusion.t_max: [2, 5, 10], fusion.eta: [0, 10]}'
                                          the settings to try: every point of the product
        tune.baselines=[dqn,rudder]       methods evaluated once on the same seeds
        tune.out=FILE.json                every row as JSON
        backend.name=ray backend.threads=1   the points as Ray tasks
        section.key=value                 any other setting, applied to every point (e.g. fusion.budget=null)

      == Config (the pipeline's defaults beside these: an unknown key names the nearest ones) ==
      $CONFIG
      ${hydra.help.footer}
