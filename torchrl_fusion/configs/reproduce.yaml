# recipes/reproduce.py: the paper's tables (results/manifest.yaml). Its own settings are the `reproduce` section;
# `backend` says where the units run; every other override (section.key=value, checked against the pipeline's
# schema as a stage recipe's are) is applied to every run's config, e.g. evaluate.seeds=10 env.num_workers=8.
defaults:
  - reproduce_schema
  - _hydra
  - env: grid
  - _self_
hydra:
  help:
    app_name: recipes/reproduce.py
    header: |
      ${hydra.help.app_name}: evaluates every run of results/manifest.yaml from its committed checkpoints and rewrites
      results/<table>/README.md (reproduce.train=true: first trains what a run has no checkpoint for). Runs from the
      repository root.
    template: |
      ${hydra.help.header}
      == Its settings ==
        reproduce.only=[TABLE,...]        table folders of results/ (or FOLDER/RUN) to process (null: every table)
        reproduce.train=true              train the stages a run has no checkpoint for
        reproduce.evaluate=false          with train: train only; alone: rewrite the tables from the last evaluations
        reproduce.regenerate_trajectories=true
                                          collect the task runs' trajectory storages again (not committed), checked
                                          against the committed task checkpoints bit for bit, and nothing else
        backend.name=ray                  run the training stages and evaluation units as Ray tasks
                                          (backend.address, backend.num_cpus, backend.threads, backend.max_retries;
                                          pip install '.[ray]'); the tables are the same
        section.key=value                 any other setting, applied to every run (e.g. evaluate.seeds=10
                                          evaluate.episodes=300 env.num_workers=8)

      == Config (the pipeline's defaults beside these: an unknown key names the nearest ones) ==
      $CONFIG
      ${hydra.help.footer}
