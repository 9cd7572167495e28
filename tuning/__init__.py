"""Optuna studies for the sb3-uav learners (``sb3-uav tune``, docs/tuning.md) and the
benchmark grid as a study many workers share (``sb3-uav benchmark --storage``,
:mod:`sb3_uav.tuning.grid`; docs/benchmark.md). ``from sb3_uav.tuning.study import open_study``.

The names below need no Optuna, so the CLI can offer them without importing it.
"""

if __name__ == "tuning":
    # Loaded by the old name: hand out the installed package, and its modules as tuning.X
    # when imported (Optuna loads with the modules that need it, as before).
    from sb3_uav._aliases import alias_package

    alias_package("tuning", "sb3_uav.tuning")
else:
    SAMPLERS = ("tpe", "random", "nsga2", "cmaes")
    """``--sampler`` choices (:func:`sb3_uav.tuning.study.make_sampler`)."""

    PRUNERS = ("median", "halving", "none")
    """``--pruner`` choices (:func:`sb3_uav.tuning.study.make_pruner`)."""

    OBJECTIVES = ("single", "pareto")
    """``single``: maximise the mean held-out return; ``pareto``: minimise (mean AoI, mean
    energy)."""
