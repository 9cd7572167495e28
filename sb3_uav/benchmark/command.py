"""``sb3-uav benchmark`` itself: the parsed arguments to a preset, a run and its report.

The arguments are added by ``sb3_uav.cli.commands`` (``_add_benchmark_arguments``), whose parser is
built without this package's imports; :func:`run` runs the subcommand: it checks every run of
the preset (``sb3_uav.benchmark.checks.check_runs``) and locks ``--out`` before the first one
starts.
``--storage`` (the grid as an Optuna study, :mod:`sb3_uav.benchmark.grid`) needs the tuning
extra, ``pip install 'sb3-uav[tuning]'``.
"""

from __future__ import annotations

import argparse
import contextlib
import signal
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from sb3_uav.benchmark.checks import check_runs
from sb3_uav.benchmark.preset import (
    BenchmarkError,
    BenchmarkPreset,
    builtin_presets,
    load_preset,
    override_preset,
)
from sb3_uav.benchmark.report import draw
from sb3_uav.benchmark.runner import run_benchmark
from sb3_uav.cli_args import check_device
from sb3_uav.files import OutputLock, OutputLocked

__all__ = ["output_lock", "preset_from_args", "run"]

OVERRIDE_ARGUMENTS = (
    "episodes",
    "seeds",
    "aoi_weights",
    "learners",
    "heuristics",
    "n_envs",
    "curve_every",
)
"""The ``argparse`` destinations of the flags that override the preset's values (and
``config``, ``--config``, read into the preset's ``scenario``)."""


def preset_from_args(args: argparse.Namespace) -> BenchmarkPreset:
    """The preset of ``--preset`` with the override flags applied (:func:`override_preset`).

    :param args: parsed ``sb3-uav benchmark`` arguments.
    """
    preset = load_preset(args.preset)
    given = {name: getattr(args, name, None) for name in OVERRIDE_ARGUMENTS}
    config = getattr(args, "config", None)
    if config is not None:
        from sb3_uav.scenarios import scenario_values

        try:
            given["scenario"] = scenario_values(config, "--config")
        except ValueError as error:
            raise BenchmarkError(str(error)) from None
    return override_preset(preset, **given)


@contextlib.contextmanager
def output_lock(out: str | Path, parser: argparse.ArgumentParser) -> Iterator[None]:
    """Hold ``OUT/benchmark.lock`` (:class:`sb3_uav.files.OutputLock`, the lock ``train``
    takes) for the block: a second benchmark on the same ``--out`` is refused in one line
    naming the first one's PID. The OS releases the lock of a process that died, so the
    lock file it leaves (with its dead PID) is taken over."""
    with contextlib.ExitStack() as stack:
        try:
            stack.enter_context(OutputLock(Path(out) / "benchmark"))
        except OutputLocked as error:
            parser.error(f"--out: {error}")
        except OSError as error:
            parser.error(f"--out {str(out)!r}: cannot lock it: {error.strerror or error}")
        yield


def run(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """Run ``sb3-uav benchmark`` with parsed arguments; return the exit code.

    :param args: the parsed arguments.
    :param parser: the subcommand's parser (usage errors end through ``parser.error``).
    """
    given = [
        f"--{name.replace('_', '-')}"
        for name in OVERRIDE_ARGUMENTS
        if getattr(args, name, None) is not None
    ]
    if getattr(args, "config", None) is not None:
        given.append("--config")
    if given and (args.list_presets or args.replot):
        mode = "--list-presets" if args.list_presets else "--replot"
        parser.error(f"{', '.join(given)}: no effect with {mode}, which trains nothing")
    if args.list_presets:
        for name, values in builtin_presets().items():
            print(f"{name}: {' '.join(str(values.get('description', '')).split())}")
        return 0
    if args.replot and getattr(args, "storage", None):
        return _replot_from_storage(args, parser)
    if args.replot:
        # A folder that is not there is not made by the lock: draw says what it lacks.
        folder = Path(args.out).is_dir()
        with output_lock(args.out, parser) if folder else contextlib.nullcontext():
            try:
                draw(args.out)
            except BenchmarkError as error:
                parser.error(f"--replot: {error}")
        print(f"redrew the figures and table.md in {args.out}")
        return 0
    try:
        args.device = check_device(args.device)
    except ValueError as error:
        parser.error(f"--device: {error}")
    try:
        preset = preset_from_args(args)
        # Every run checked before the first starts: a bad one is not a FAILED line after
        # the others have spent their CPU.
        notes = check_runs(preset, None if getattr(args, "storage", None) else args.out)
    except BenchmarkError as error:
        message = str(error)
        parser.error(message if message.startswith("--") else f"--preset: {message}")
    if getattr(args, "retry_failed", False) and not getattr(args, "storage", None):
        parser.error("--retry-failed re-queues the failed runs of a grid study: give --storage")
    with output_lock(args.out, parser):
        print(f"preset {preset.name}: {' '.join(preset.description.split())}")
        if preset.small_budget:
            print("SMALL BUDGET: a quick check of the pipeline, not a reproduction of the paper.")
        print(f"budget: {preset.budget_line()}")
        for note in notes:
            print(f"note: {note}")
        if getattr(args, "storage", None):
            return _run_grid(args, parser, preset)
        return _run_here(args, parser, preset)


def _run_here(
    args: argparse.Namespace, parser: argparse.ArgumentParser, preset: BenchmarkPreset
) -> int:
    """The runs of ``preset`` in this call (no grid), with ``--out`` locked."""
    print(f"{len(preset.jobs())} runs into {args.out} with {args.jobs} job(s)")
    try:
        summary = run_benchmark(
            preset,
            args.out,
            jobs=args.jobs,
            progress_bar=not args.no_progress,
            device=args.device,
            torch_threads=args.torch_threads,
            # Checked in run(), before --out was locked.
            check=False,
        )
    except BenchmarkError as error:
        parser.error(str(error))
    except KeyboardInterrupt as interrupt:
        # Ctrl-C, or SIGTERM (the workers were stopped first, each learner checkpointed).
        signum = getattr(interrupt, "signum", signal.SIGINT)
        print(
            f"interrupted ({signal.Signals(signum).name}): finished runs are kept in "
            f"{args.out}/runs; rerun to resume"
        )
        return 128 + signum
    _print_table(args.out)
    print(
        f"{summary.trained} runs done, {summary.skipped} reused, {len(summary.failed)} failed, "
        f"in {summary.wall_seconds:.0f} s; outputs in {args.out}"
    )
    for name, message in summary.failed.items():
        print(f"FAILED {name}: {message}")
    return 1 if summary.failed else 0


def _open_storage(args: argparse.Namespace, parser: argparse.ArgumentParser) -> Any:
    try:
        import optuna  # noqa: F401  (the tuning extra)
    except ModuleNotFoundError as error:
        if error.name != "optuna":
            raise
        parser.error(
            "--storage needs Optuna, in the tuning extra: pip install 'sb3-uav[tuning]' "
            '(in a checkout: pip install -e ".[tuning]")'
        )
    from sb3_uav.tuning.cli import heartbeat_from_args
    from sb3_uav.tuning.storage import StorageError, make_storage

    try:
        return make_storage(args.storage, heartbeat_from_args(args))
    except (StorageError, ValueError) as error:
        parser.error(str(error))


def _run_grid(args: argparse.Namespace, parser: argparse.ArgumentParser, preset: Any) -> int:
    from sb3_uav.benchmark.grid import open_grid
    from sb3_uav.tuning.storage import redact

    storage = _open_storage(args, parser)
    study_name = args.study_name or f"benchmark-{preset.name}"
    try:
        study = open_grid(preset, study_name, storage)
    except BenchmarkError as error:
        parser.error(str(error))
    print(
        f"grid study {study_name!r} in {redact(args.storage)}: {len(preset.jobs())} runs, "
        f"shared with every worker of this study; outputs of this worker in {args.out}"
    )
    try:
        summaries = _work(args, preset, study, storage_url=args.storage)
    except BenchmarkError as error:
        parser.error(str(error))
    except KeyboardInterrupt as interrupt:
        signum = getattr(interrupt, "signum", signal.SIGINT)
        print(
            f"interrupted ({signal.Signals(signum).name}): the runs in progress are re-queued; "
            f"rerun to rejoin {study_name!r}"
        )
        return 128 + signum
    _print_table(args.out)
    failed = {name: message for summary in summaries for name, message in summary.failed.items()}
    retried = sorted(number for summary in summaries for number in summary.retried)
    last = summaries[-1]
    print(
        f"{sum(s.done_here for s in summaries)} runs done by this call, "
        f"{sum(s.duplicates for s in summaries)} duplicate trials skipped, {len(failed)} failed; "
        f"the grid has {last.complete} of {last.runs} runs complete; "
        f"{max(s.wall_seconds for s in summaries):.0f} s; outputs in {args.out}"
    )
    if retried:
        print(f"re-queued the runs of dead workers (trials {', '.join(map(str, retried))})")
    for name, message in failed.items():
        print(f"FAILED {name}: {message} (--retry-failed re-queues it)")
    if last.complete < last.runs and not failed:
        print("some runs failed in other workers: sb3-uav benchmark ... --retry-failed")
    return 1 if last.complete < last.runs else 0


def _work(args: argparse.Namespace, preset: Any, study: Any, storage_url: str) -> list[Any]:
    """Run this call's workers (``--jobs`` processes, or this one) on the grid study."""
    from sb3_uav.benchmark.grid import (
        grid_records,
        grid_worker,
        requeue_failed,
        work_on_grid,
        write_grid_outputs,
    )
    from sb3_uav.tuning.cli import heartbeat_from_args

    if args.retry_failed:
        requeue_failed(study, preset)
    common = {"out": args.out, "device": args.device}
    if args.jobs == 1:
        return [work_on_grid(study, preset, progress_bar=not args.no_progress, **common)]
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    from sb3_uav.benchmark.workers import (
        init_worker,
        run_in_worker,
        workers_stop_with_this_process,
    )

    heartbeat = heartbeat_from_args(args)
    context = multiprocessing.get_context("spawn")
    with (
        ProcessPoolExecutor(args.jobs, mp_context=context, initializer=init_worker) as pool,
        workers_stop_with_this_process(pool),
    ):
        futures = [
            pool.submit(
                run_in_worker, grid_worker, storage_url, heartbeat, study.study_name, preset,
                **common,
            )
            for _ in range(args.jobs)
        ]  # fmt: skip
        summaries = [future.result() for future in futures]
    write_grid_outputs(grid_records(study, preset), preset, args.out)
    return summaries


def _replot_from_storage(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    from sb3_uav.benchmark.grid import replot_from_storage

    if not args.study_name:
        parser.error("--replot --storage URL needs the grid's --study-name")
    storage = _open_storage(args, parser)
    with output_lock(args.out, parser):
        try:
            count = replot_from_storage(args.study_name, storage, args.out)
        except BenchmarkError as error:
            parser.error(f"--replot: {error}")
    print(f"wrote the tables and figures of {count} runs of {args.study_name!r} into {args.out}")
    return 0


def _print_table(out: Path) -> None:
    table = Path(out) / "table.md"
    if table.exists():
        print(table.read_text(encoding="utf-8"))
