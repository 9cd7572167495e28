"""``sb3-uav benchmark``: train every learner over a lambda grid and seeds, evaluate every
method on the same held-out layouts, and write the paper's Fig. 3 / Fig. 4 and a table.

::

    sb3-uav benchmark --preset quick --out results/ --jobs 2
    sb3-uav benchmark --preset paper --out results/ --jobs 32
    sb3-uav benchmark --preset paper --episodes 2000 --seeds 0 1 --aoi-weights 0.5 \\
        --learners cadtc ddpg --heuristics auction --out results/   # a smaller paper run
    sb3-uav benchmark --preset my_preset.yaml --out results/    # base: quick + changes
    sb3-uav benchmark --replot --out results/                   # redraw from the tables

A preset (``sb3_uav/hyperparams/benchmark_presets.yaml``) lists the learners, heuristics,
lambdas (``aoi_weight``) and seeds, and gives the training budget in **env steps**, equal
for every learner: the engine converts it to SB3 timesteps, x N for the per-agent learners
(one timestep per agent transition) and x 1 for the centralized MADDPG/MATD3 (one per joint
transition); ``results.csv`` reports both. The flags ``--episodes`` (``env_steps = episodes
x T``), ``--seeds``, ``--aoi-weights``, ``--learners``, ``--heuristics`` and ``--n-envs``
override the preset's values; the resolved preset records them (``overrides``).

Every (method, lambda, seed) is one independent run. A finished run writes
``OUT/runs/<method>_lam<lambda>_seed<seed>.json`` (e.g. ``cadtc_lam0.5_seed0.json``) and is
never redone, so a crashed or interrupted benchmark resumes where it stopped (a learner with
mid-run checkpoints resumes from its newest one); ``--jobs K`` runs K at once in separate
processes, each on one torch thread. Learners are trained with
:func:`sb3_uav.training.train`, whose held-out evaluation hook gives the learning-curve
points; then every final model and every heuristic is evaluated with
:func:`sb3_uav.evaluation.evaluate_on_heldout` on the same ``eval_episodes`` layouts (evaluation
seed ``eval_seed``).

Outputs in ``OUT``: ``results.csv`` (one row per method x lambda x seed: means, 95% CI
half-widths over the layouts, budget, wall and CPU time), ``episodes.csv`` (every evaluated
layout), ``curves.csv`` (learning-curve points with the training CPU seconds up to each),
``fig3_learning_curves.png``, ``fig4_pareto.png``, ``hypervolume.png``, ``table.md`` (per
method and lambda, aggregated over seeds; see :func:`sb3_uav.plot_data.aggregate`),
``preset.yaml`` (the resolved preset) and ``summary.json`` (wall time and counts of every
call that ran runs). ``--replot`` rebuilds the figures and the table from ``results.csv``,
``episodes.csv``, ``curves.csv`` and ``preset.yaml`` (plus ``summary.json`` for the
wall-time line, where present).

The package's modules, each importing only those before it:

- :mod:`sb3_uav.benchmark.preset`: :class:`BenchmarkPreset`, :func:`load_preset`, the
  built-in presets, :func:`override_preset`, :class:`Job`;
- :mod:`sb3_uav.benchmark.report`: the CSV tables written and read back
  (:func:`load_results`), the figures and ``table.md`` (:func:`draw`,
  :func:`markdown_table`);
- :mod:`sb3_uav.benchmark.runner`: :func:`run_job`, :func:`run_benchmark`, the run files;
- :mod:`sb3_uav.benchmark.command`: ``sb3-uav benchmark`` (:func:`run`).

With ``--storage`` the grid is an Optuna study shared by many workers
(:mod:`sb3_uav.benchmark.grid`, in the ``tuning`` extra, ``pip install 'sb3-uav[tuning]'``;
docs/benchmark.md).
"""

from __future__ import annotations

from sb3_uav.benchmark.command import preset_from_args, run
from sb3_uav.benchmark.preset import (
    OVERRIDE_FLAGS,
    PRESETS_RESOURCE,
    BenchmarkError,
    BenchmarkPreset,
    Job,
    builtin_presets,
    load_preset,
    override_preset,
)
from sb3_uav.benchmark.report import (
    CURVE_COLUMNS,
    EPISODE_COLUMNS,
    FIGURES,
    RESULT_COLUMNS,
    BenchmarkResults,
    draw,
    load_results,
    markdown_table,
    read_csv,
    read_invocations,
    write_tables,
)
from sb3_uav.benchmark.runner import BenchmarkSummary, run_benchmark, run_job, run_path

__all__ = [
    "CURVE_COLUMNS",
    "EPISODE_COLUMNS",
    "FIGURES",
    "OVERRIDE_FLAGS",
    "PRESETS_RESOURCE",
    "RESULT_COLUMNS",
    "BenchmarkError",
    "BenchmarkPreset",
    "BenchmarkResults",
    "BenchmarkSummary",
    "Job",
    "builtin_presets",
    "draw",
    "load_preset",
    "load_results",
    "markdown_table",
    "override_preset",
    "preset_from_args",
    "read_csv",
    "read_invocations",
    "run",
    "run_benchmark",
    "run_job",
    "run_path",
    "write_tables",
]
