"""``sb3-uav benchmark`` itself: the parsed arguments to a preset, a run and its report.

The arguments are added by ``sb3_uav.cli`` (``_add_benchmark_arguments``), whose parser is
built without this package's imports; :func:`run` runs the subcommand.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from sb3_uav.benchmark.preset import (
    OVERRIDE_FLAGS,
    BenchmarkError,
    BenchmarkPreset,
    builtin_presets,
    load_preset,
    override_preset,
)
from sb3_uav.benchmark.report import draw
from sb3_uav.benchmark.runner import run_benchmark

__all__ = ["preset_from_args", "run"]

OVERRIDE_ARGUMENTS = ("episodes", "seeds", "aoi_weights", "learners", "heuristics", "n_envs")
"""The ``argparse`` destinations of the flags that override the preset's values."""


def preset_from_args(args: argparse.Namespace) -> BenchmarkPreset:
    """The preset of ``--preset`` with the override flags applied (:func:`override_preset`).

    :param args: parsed ``sb3-uav benchmark`` arguments.
    """
    preset = load_preset(args.preset)
    given = {name: getattr(args, name, None) for name in OVERRIDE_ARGUMENTS}
    return override_preset(preset, **given)


def run(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """Run ``sb3-uav benchmark`` with parsed arguments; return the exit code.

    :param args: the parsed arguments.
    :param parser: the subcommand's parser (usage errors end through ``parser.error``).
    """
    given = [
        OVERRIDE_FLAGS[name] for name in OVERRIDE_ARGUMENTS if getattr(args, name, None) is not None
    ]
    if given and (args.list_presets or args.replot):
        mode = "--list-presets" if args.list_presets else "--replot"
        parser.error(f"{', '.join(given)}: no effect with {mode}, which trains nothing")
    if args.list_presets:
        for name, values in builtin_presets().items():
            print(f"{name}: {' '.join(str(values.get('description', '')).split())}")
        return 0
    if args.replot:
        try:
            draw(args.out)
        except BenchmarkError as error:
            parser.error(f"--replot: {error}")
        print(f"redrew the figures and table.md in {args.out}")
        return 0
    try:
        preset = preset_from_args(args)
    except BenchmarkError as error:
        message = str(error)
        parser.error(message if message.startswith("--") else f"--preset: {message}")
    print(f"preset {preset.name}: {' '.join(preset.description.split())}")
    if preset.small_budget:
        print("SMALL BUDGET: a quick check of the pipeline, not a reproduction of the paper.")
    print(f"budget: {preset.budget_line()}")
    if preset.learners and not 0 < preset.curve_every_env_steps <= preset.env_steps:
        print(
            f"note: no learning-curve point (curve_every_env_steps = "
            f"{preset.curve_every_env_steps:,}, budget {preset.env_steps:,} env steps): Fig. 3 "
            "stays empty"
        )
    print(f"{len(preset.jobs())} runs into {args.out} with {args.jobs} job(s)")
    try:
        summary = run_benchmark(
            preset, args.out, jobs=args.jobs, progress_bar=not args.no_progress, device=args.device
        )
    except BenchmarkError as error:
        parser.error(str(error))
    except KeyboardInterrupt:
        print(f"interrupted: finished runs are kept in {args.out}/runs; rerun to resume")
        return 130
    table = Path(args.out) / "table.md"
    if table.exists():
        print(table.read_text(encoding="utf-8"))
    print(
        f"{summary.trained} runs done, {summary.skipped} reused, {len(summary.failed)} failed, "
        f"in {summary.wall_seconds:.0f} s; outputs in {args.out}"
    )
    for name, error in summary.failed.items():
        print(f"FAILED {name}: {error}")
    return 1 if summary.failed else 0
