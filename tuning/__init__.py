"""Optuna studies for the sb3-uav learners (``sb3-uav tune``; see docs/tuning.md).

The names below need no Optuna, so the CLI can offer them without importing it.
"""

SAMPLERS = ("tpe", "random", "nsga2", "cmaes")
"""``--sampler`` choices (:func:`tuning.study.make_sampler`)."""

PRUNERS = ("median", "halving", "none")
"""``--pruner`` choices (:func:`tuning.study.make_pruner`)."""

OBJECTIVES = ("single", "pareto")
"""``single``: maximise the mean held-out return; ``pareto``: minimise (mean AoI, mean energy)."""
