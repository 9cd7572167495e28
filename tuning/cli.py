"""``sb3-uav tune``: Optuna studies of a learner's hyperparameters or of the AoI/energy front.

``TUNE`` is the subcommand; ``sb3_uav.cli.commands`` registers it. Only the standard library,
``sb3_uav.cli_args`` and ``sb3_uav.tuning`` (names, no Optuna) are imported at module level:
Optuna (the ``tuning`` extra, ``pip install 'sb3-uav[tuning]'``) and torch load when the
subcommand runs, so ``sb3-uav`` and ``sb3-uav tune --help`` work without Optuna, and
``sb3-uav tune`` without it says which extra to install. Example::

    sb3-uav tune --algo cadtc --n-trials 50 --env-steps 10000 --seeds-per-trial 2 \\
        --storage postgresql://user:password@db-host/studies --export best.yaml

Outputs go under ``--log-dir/<study name>/``: ``trial_000N/`` (each trial's models and
TensorBoard runs), ``trials.csv``, ``pareto_front.csv`` (Pareto studies) and ``plots/``.
"""

from __future__ import annotations

import argparse
import glob
import signal
import sys
import tempfile
from pathlib import Path
from typing import Any

from sb3_uav.cli_args import (
    VALIDATION_EVAL_SEED,
    Subcommand,
    add_budget_arguments,
    add_config_arguments,
    add_torch_threads_argument,
    config_from_args,
    learner_name,
    learner_names,
    non_empty_text,
    non_negative_int,
    positive_float,
    positive_int,
    set_torch_threads,
    timesteps_per_env_step,
)

from . import OBJECTIVES, PRUNERS, SAMPLERS

MISSING_OPTUNA = (
    "sb3-uav tune needs Optuna, in the tuning extra: pip install 'sb3-uav[tuning]' "
    '(in a checkout: pip install -e ".[tuning]")'
)
"""The one-line error of ``sb3-uav tune`` where Optuna cannot be imported."""


def add_heartbeat_arguments(group: argparse._ArgumentGroup) -> None:
    """``--heartbeat-interval``, ``--grace-period`` and ``--max-retry``: how the workers of an
    RDB storage tell dead ones (``sb3-uav tune`` and ``sb3-uav benchmark --storage``); read
    them back with :func:`heartbeat_from_args`."""
    group.add_argument(
        "--heartbeat-interval",
        type=positive_int,
        default=60,
        help="seconds between a running trial's heartbeats (default 60)",
    )
    group.add_argument(
        "--grace-period",
        type=positive_int,
        help="seconds without heartbeat before a trial counts as dead, more than the interval "
        "(default 2x interval)",
    )
    group.add_argument(
        "--max-retry",
        type=non_negative_int,
        default=3,
        help="times a dead worker's trial is re-queued (default 3)",
    )


def heartbeat_from_args(args: argparse.Namespace) -> Any:
    """The :class:`sb3_uav.tuning.storage.Heartbeat` of :func:`add_heartbeat_arguments`'s flags
    (imports Optuna)."""
    from .storage import Heartbeat

    return Heartbeat(args.heartbeat_interval, args.grace_period, args.max_retry)


def _add_tune_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--algo", required=True, type=learner_name, choices=learner_names(), help="the learner"
    )
    parser.add_argument(
        "--objective",
        default="single",
        choices=OBJECTIVES,
        help="single: maximise the mean held-out return at the scenario's aoi_weight; "
        "pareto: minimise (mean AoI, mean energy) with aoi_weight searched (default single)",
    )
    parser.add_argument(
        "--aoi-weight-grid",
        type=_weights,
        metavar="W1,W2,...",
        help="pareto: cycle trials through these AoI weights instead of searching it",
    )
    study = parser.add_argument_group("study")
    study.add_argument(
        "--study-name",
        type=non_empty_text,
        help="study to create or resume/join (default <algo>-<objective>)",
    )
    study.add_argument(
        "--storage",
        metavar="URL",
        help="sqlite:///FILE.db, postgresql://USER:PASSWORD@HOST/DB or journal:///FILE.log "
        "(default: sqlite file sb3-uav-studies.db in the working directory)",
    )
    study.add_argument(
        "--n-trials",
        type=non_negative_int,
        default=20,
        help="the study's target of finished trials, over all workers and earlier calls "
        "(0: only report and export; default 20)",
    )
    study.add_argument(
        "--timeout", type=positive_float, metavar="SECONDS", help="stop starting trials after"
    )
    study.add_argument(
        "--n-jobs", type=positive_int, default=1, help="parallel trials in this process"
    )
    study.add_argument("--sampler", default="tpe", choices=SAMPLERS, help="(default tpe)")
    study.add_argument("--sampler-seed", type=non_negative_int, help="the sampler's seed")
    study.add_argument(
        "--population-size", type=positive_int, default=50, help="nsga2 generation size"
    )
    study.add_argument(
        "--pruner",
        default="median",
        choices=PRUNERS,
        help="(default median; pareto studies are never pruned)",
    )
    study.add_argument(
        "--pruner-startup-trials",
        type=non_negative_int,
        default=5,
        help="median pruner: finished trials before pruning starts (default 5)",
    )
    study.add_argument(
        "--pruner-warmup-steps",
        type=non_negative_int,
        default=0,
        help="median pruner: env steps of a trial before it may be pruned (default 0)",
    )
    study.add_argument(
        "--enqueue",
        type=Path,
        metavar="PARAMS.yaml",
        help="a mapping of the space's parameter names to values, run as the next trial unless "
        "the study already holds it (e.g. the defaults, to compare the tuned against)",
    )
    workers = parser.add_argument_group("workers (RDB storages)")
    add_heartbeat_arguments(workers)
    workers.add_argument(
        "--cleanup",
        action="store_true",
        help="only fail the trials of dead workers (RUNNING without a heartbeat for the grace "
        "period; every call does it at its start and end), report them and the study; "
        "re-queued if the study has fewer than --n-trials finished",
    )
    trial = parser.add_argument_group("each trial")
    # 4,000 env steps: the former default of 20,000 timesteps of the per-agent learners, N = 5.
    add_budget_arguments(trial, default_env_steps=4_000, per="of each training run")
    trial.add_argument(
        "--seeds-per-trial",
        type=positive_int,
        default=1,
        help="training runs per trial, seeds --seed, --seed+1, ... (default 1)",
    )
    trial.add_argument("--seed", type=non_negative_int, default=0, help="first seed (default 0)")
    trial.add_argument("--n-envs", type=positive_int, default=1, help="env copies (default 1)")
    trial.add_argument(
        "--eval-freq",
        type=non_negative_int,
        default=1_000,
        help="env steps between held-out evaluations reported to the pruner (default 1000)",
    )
    trial.add_argument(
        "--eval-episodes",
        type=positive_int,
        default=20,
        help="held-out layouts per evaluation (default 20)",
    )
    trial.add_argument(
        "--eval-seed",
        type=non_negative_int,
        default=VALIDATION_EVAL_SEED,
        help="evaluation seed of the trials (layouts from EVAL_SEED_OFFSET + seed; default "
        f"{VALIDATION_EVAL_SEED}: the validation layouts, apart from the results' test "
        "layouts of seed 0; a study made before this default needs --eval-seed 0 to resume)",
    )
    trial.add_argument(
        "--hyperparams",
        type=Path,
        metavar="FILE.yaml",
        help="fixed changes to the learner's defaults; parameters they set are not searched",
    )
    trial.add_argument(
        "--space", type=Path, metavar="FILE.yaml", help="search space replacing the learner's"
    )
    trial.add_argument(
        "--max-loss",
        type=float,
        default=1e10,
        help="a training loss above this ends the trial as diverged (default 1e10)",
    )
    trial.add_argument("--device", default="cpu", help="torch device (default cpu)")
    add_torch_threads_argument(trial, "this worker's trials")
    output = parser.add_argument_group("results")
    output.add_argument(
        "--log-dir",
        type=Path,
        default=Path("runs/tune"),
        help="run folder: <log-dir>/<study>/trial_000N/ ... (default runs/tune)",
    )
    output.add_argument(
        "--export",
        type=Path,
        metavar="best.yaml",
        help="write the best hyperparameters (pareto: one file per front trial) in the "
        "format of `sb3-uav train --hyperparams`",
    )
    output.add_argument(
        "--export-trial", type=non_negative_int, metavar="N", help="export trial N instead"
    )
    output.add_argument(
        "--overwrite",
        action="store_true",
        help="let --export replace a file that is not an earlier export of this study "
        "(refused without it; an earlier export of the study is always redone)",
    )
    output.add_argument("--no-plots", action="store_true", help="skip the PNG/HTML plots")
    add_config_arguments(parser)


def _check_writable(flag: str, path: Path, folder: Path) -> None:
    """ValueError unless ``folder`` can be written or created: tried on its nearest existing
    folder, creating nothing, so a later refusal leaves no trace (``/proc/x`` or a path under a
    file would fail after the trials).

    :param flag: the option, for the message (``--export``).
    :param path: its value, for the message.
    :param folder: where it writes.
    """
    existing = folder
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise ValueError(f"{flag} {path}: {existing} is a file, not a folder: pick another place")
    try:
        with tempfile.TemporaryFile(dir=existing):
            pass
    except OSError as error:
        raise ValueError(
            f"{flag} {path}: cannot write in {existing} ({error.strerror or error}): pick "
            "another place"
        ) from None


def _check_export_target(path: Path, study_name: str, overwrite: bool) -> None:
    """ValueError when ``--export`` cannot be written, or would replace (without
    ``overwrite``) a file that is not an earlier export of ``study_name`` (its first line
    names the study): ``path`` itself, or for a Pareto study one of the
    ``<stem>_trial<N><suffix>`` files beside it."""
    _check_writable("--export", path, path.parent)
    header = f"# sb3-uav tune: study {study_name!r},"
    candidates = [path, *path.parent.glob(f"{glob.escape(path.stem)}_trial*{path.suffix}")]
    for candidate in candidates:
        if candidate.is_dir():
            raise ValueError(f"--export {path}: {candidate} is a folder: name a YAML file")
        if overwrite or not candidate.exists():
            continue
        try:
            with candidate.open(encoding="utf-8", errors="replace") as file:
                first = file.readline()
        except OSError as error:
            raise ValueError(f"--export {path}: cannot read {candidate}: {error}") from None
        if not first.startswith(header):
            raise ValueError(
                f"--export {path}: {candidate} exists and is not an export of study "
                f"{study_name!r}: give --overwrite to replace it, or export to another file"
            )


def _run_tune(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    try:
        import optuna  # noqa: F401  (the tuning extra; .study needs it)
    except ModuleNotFoundError as error:
        if error.name != "optuna":
            raise
        print(f"error: {MISSING_OPTUNA}", file=sys.stderr)
        return 1
    import yaml

    from sb3_uav.learners.registry import load_hyperparams

    from .objective import Objective, TuningSetup
    from .storage import make_storage, redact
    from .study import (
        TrialProgress,
        check_space,
        default_study_name,
        fail_stale_trials,
        finished_trials,
        make_pruner,
        make_sampler,
        open_study,
        run_study,
    )

    config = config_from_args(args, parser)
    if args.export_trial is not None and args.export is None:
        parser.error("--export-trial needs --export FILE.yaml")
    set_torch_threads(args.torch_threads)
    try:
        per_step = timesteps_per_env_step(args.algo, config)
        setup = TuningSetup(
            algo=args.algo,
            objective=args.objective,
            config=config,
            timesteps=args.env_steps * per_step,
            seeds=tuple(range(args.seed, args.seed + args.seeds_per_trial)),
            n_envs=args.n_envs,
            eval_freq=args.eval_freq * per_step,
            eval_episodes=args.eval_episodes,
            eval_seed=args.eval_seed,
            hyperparams=load_hyperparams(args.hyperparams, args.algo) if args.hyperparams else {},
            space_file=None if args.space is None else str(args.space),
            aoi_weight_grid=args.aoi_weight_grid,
            max_loss=args.max_loss,
            device=args.device,
        )
        sampler = make_sampler(
            args.sampler,
            seed=args.sampler_seed,
            multi_objective=args.objective == "pareto",
            population_size=args.population_size,
        )
        pruner = make_pruner(
            args.pruner, args.pruner_startup_trials, args.pruner_warmup_steps * per_step
        )
        study_name = args.study_name or default_study_name(setup)
        # Before the storage and the study: a refusal costs nothing, a lost file is lost, and
        # an unwritable place would fail after the trials.
        if args.export is not None:
            _check_export_target(args.export, study_name, args.overwrite)
        if not args.cleanup:
            _check_writable("--log-dir", args.log_dir, args.log_dir / study_name)
        # open_study checks the space too, but after make_storage has created the file.
        check_space(setup)
        heartbeat = heartbeat_from_args(args)
        storage = make_storage(args.storage, heartbeat)
        study = open_study(setup, study_name, storage, sampler, pruner)
        enqueued = _enqueue(study, setup, args.enqueue) if args.enqueue else None
    except (ValueError, OSError, yaml.YAMLError) as error:
        parser.error(str(error))
    if enqueued is not None:
        print(f"enqueued {args.enqueue}: {enqueued}")
    if args.objective == "pareto" and args.pruner != "none":
        print("note: pareto studies are not pruned (Optuna prunes single-objective studies)")
    where = redact(args.storage) if args.storage else "the default SQLite file"
    print(f"study {study_name!r} in {where}: algo {args.algo}, objective {args.objective}")
    folder = args.log_dir / study_name
    grace = heartbeat.grace_period or 2 * heartbeat.interval

    def clean_up() -> None:
        # A trial whose worker died stays RUNNING until someone fails it: do it at the start
        # and end of every call, re-queued while the study has trials left to run.
        retry = finished_trials(study) < args.n_trials
        _print_stale(fail_stale_trials(study, retry=retry), retry, grace, args.n_trials)

    clean_up()
    if args.cleanup:
        if not _has_heartbeat(study):
            print("--cleanup: this storage keeps no heartbeat: dead workers cannot be told")
        print(f"trials: {_counts(study)}")
        return 0
    # SIGTERM anywhere in the study (a trial's training installs its own handler, which
    # checkpoints first) ends the running trial as FAIL with the reason, and the call with
    # 128 + 15, as Ctrl-C does with 130: no traceback.
    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        run_study(
            study,
            Objective(setup, folder),
            args.n_trials,
            timeout=args.timeout,
            n_jobs=args.n_jobs,
            callbacks=[TrialProgress(args.n_trials, workers=args.n_jobs)],
        )
    except KeyboardInterrupt as interrupt:
        print(f"interrupted: rerun the same command to resume study {study_name!r}")
        return 128 + getattr(interrupt, "signum", signal.SIGINT)
    finally:
        signal.signal(signal.SIGTERM, previous)
    clean_up()
    return _report(study, folder, args)


class StudyInterrupted(KeyboardInterrupt):
    """SIGTERM outside a trial's training (e.g. in its final evaluation)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def _interrupt(signum: int, frame: Any) -> None:
    raise StudyInterrupted(signum)


def _enqueue(study: Any, setup: Any, path: Path) -> str:
    """Enqueue the parameters of the YAML mapping ``path`` (unless the study holds them).

    :raises ValueError: the file is no mapping, names parameters the space does not search,
        misses some of them, or holds a value outside a parameter's range.
    """
    from sb3_uav.files import read_yaml_mapping

    from .samplers import to_hyperparams

    params = read_yaml_mapping(path, "--enqueue")
    known = [parameter.name for parameter in setup.space.parameters]
    unknown = sorted(set(params) - set(known))
    missing = [name for name in known if name not in params]
    if unknown or missing:
        raise ValueError(
            f"--enqueue {str(path)!r}: the space {setup.space.name} searches {known}; "
            + "; ".join(
                part
                for part in (
                    f"unknown {unknown}" if unknown else "",
                    f"missing {missing}" if missing else "",
                )
                if part
            )
        )
    for parameter in setup.space.parameters:
        value = params[parameter.name]
        if parameter.distribution == "categorical":
            if value not in list(parameter.arguments["choices"]):
                raise ValueError(
                    f"--enqueue {str(path)!r}: {parameter.name} = {value!r} is not one of "
                    f"{list(parameter.arguments['choices'])}"
                )
        elif (
            isinstance(value, bool)
            or not isinstance(value, int | float)
            or not parameter.arguments["low"] <= value <= parameter.arguments["high"]
        ):
            raise ValueError(
                f"--enqueue {str(path)!r}: {parameter.name} = {value!r} is not a number in "
                f"[{parameter.arguments['low']}, {parameter.arguments['high']}]"
            )
    to_hyperparams(setup.space, params)
    study.enqueue_trial(params, skip_if_exists=True)
    return ", ".join(f"{name}={params[name]!r}" for name in known)


def _counts(study: Any) -> str:
    from .study import state_counts

    counts = ", ".join(f"{n} {state.lower()}" for state, n in sorted(state_counts(study).items()))
    return counts or "none"


def _has_heartbeat(study: Any) -> bool:
    from optuna.storages._heartbeat import is_heartbeat_enabled

    return is_heartbeat_enabled(study._storage)


def _print_stale(trials: list[Any], retried: bool, grace: int, n_trials: int) -> None:
    if not trials:
        return
    numbers = ", ".join(str(trial.number) for trial in trials)
    if retried:
        after = "re-queued (up to --max-retry times): the study has trials left to run"
    else:
        after = f"not re-queued: the study has reached its {n_trials} finished trials"
    print(
        f"failed {len(trials)} stale trial(s) of dead workers (no heartbeat for over "
        f"{grace} s): {numbers}; {after}"
    )


def _report(study: Any, folder: Path, args: argparse.Namespace) -> int:
    from .study import (
        best_trial_summary,
        export_hyperparams,
        is_pareto,
        pareto_rows,
        trial_rows,
        write_plots,
        write_rows,
    )

    print(f"trials: {_counts(study)}")
    write_rows(trial_rows(study), folder / "trials.csv")
    code = 0
    try:
        if is_pareto(study):
            rows = pareto_rows(study)
            path = write_rows(rows, folder / "pareto_front.csv")
            print(f"Pareto front ({len(rows)} trials, {path}):")
            for row in rows:
                print(
                    f"  trial {row['trial']:>4}  aoi_weight {row['aoi_weight']:.3f}  "
                    f"mean AoI {row['mean_aoi']:.4g}  mean energy {row['mean_energy']:.4g}"
                )
        else:
            best = best_trial_summary(study)
            print(f"best trial {best['trial']}: mean held-out return {best['value']:.6g}")
            print(f"  per seed: {best['seed_returns']}")
            print(f"  mean AoI {best['mean_aoi']:.4g}, mean energy {best['mean_energy']:.4g}")
            print(f"  params: {best['params']}")
        if args.export is not None:
            for path in export_hyperparams(study, args.export, args.export_trial):
                print(f"exported {path}")
    except ValueError as error:
        print(f"no result yet: {error}", file=sys.stderr)
        code = 1
    if not args.no_plots:
        written, skipped = write_plots(study, folder / "plots")
        print(f"plots: {len(written)} files in {folder / 'plots'}")
        for line in skipped:
            print(f"  skipped {line}")
    return code


def _weights(text: str) -> tuple[float, ...]:
    try:
        weights = tuple(float(item) for item in text.split(",") if item.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"expects comma-separated numbers, got {text!r}") from None
    if not weights or any(not 0.0 <= w <= 1.0 for w in weights):
        raise argparse.ArgumentTypeError(f"expects weights in [0, 1], got {text!r}")
    return weights


TUNE = Subcommand(
    name="tune",
    help="Optuna study of a learner's hyperparameters or of the AoI/energy Pareto front",
    add_arguments=_add_tune_arguments,
    run=_run_tune,
)
"""``sb3-uav tune`` (registered by ``sb3_uav.cli.commands``)."""
