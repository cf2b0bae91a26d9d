"""The smallest scale at which the quickstart pipeline runs end to end, for tests and fault probes."""

__all__ = ["QUICKSTART_TINY"]

QUICKSTART_TINY = (
    "task.total_frames=1600",
    "task.learning_starts=200",
    "task.eps_anneal_frames=800",
    "task.eval_every=5",
    "task.eval_episodes=4",
    "intent.episodes=60",
    "intent.updates=40",
    "morl.updates=100",
    "evaluate.seeds=2",
    "evaluate.episodes=4",
    "evaluate.num_envs=4",
    # The predicted front's fitted Q evaluation at a test's scale (3000 updates by default: ~20 s a calibration).
    "fusion.calibration.fitted_updates=60",
    "fusion.continuation_updates=60",  # the continuation values the front compares (fusion.intent_values: auto)
)
"""Overrides of the ``quickstart`` config: every stage in about a minute on 2 cores (``tests/test_pipeline.py``,
``benchmarks/probe_faults.py``)."""
