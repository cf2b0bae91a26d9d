"""The recipes' hydra configs (``pkg://torchrl_fusion.configs``): ``config`` (any env: ``env=grid|pong|highway``),
``quickstart``, and the ``env`` group, one file per built-in environment. The schema and every default are in
:mod:`torchrl_fusion.pipeline.config`."""
