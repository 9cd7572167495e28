"""Optuna studies for the sb3-uav learners (``sb3-uav tune``; docs/tuning.md).

``from sb3_uav.tuning.study import open_study, run_study``. The names below need no Optuna, so
the CLI can offer them without importing it.
"""

SAMPLERS = ("tpe", "random", "nsga2", "cmaes")
"""``--sampler`` choices (:func:`sb3_uav.tuning.study.make_sampler`)."""

PRUNERS = ("median", "halving", "none")
"""``--pruner`` choices (:func:`sb3_uav.tuning.study.make_pruner`)."""

OBJECTIVES = ("single", "pareto")
"""``single``: maximise the mean held-out return; ``pareto``: minimise (mean AoI, mean
energy)."""
