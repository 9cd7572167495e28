"""``sb3-uav benchmark``: train every learner over a lambda grid and seeds, evaluate every
method on the same held-out layouts, and write the paper's Fig. 3 / Fig. 4 and a table.

Presets, budgets, resuming, outputs and this package's modules (trained, preset, report,
checks, runner, grid, command, each importing only those before it): docs/benchmark.md.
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
