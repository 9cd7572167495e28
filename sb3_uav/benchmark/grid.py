"""The benchmark grid as an Optuna study: any number of workers, on any number of machines.

``sb3-uav benchmark --preset paper --storage postgresql://... --study-name paper-grid``
started on several machines shares one grid (method x lambda x seed). Optuna's RDB storage
is the work queue:

- **Trials are grid points.** Each run of the preset is an enqueued trial with the one
  parameter ``run`` (the run's name, ``cadtc_lam0.5_seed0``). A worker takes a WAITING
  trial with the storage's atomic WAITING -> RUNNING change, which at most one worker wins,
  runs it with :func:`sb3_uav.benchmark.runner.run_job` and completes it with the held-out
  return as its value and the whole run record (metrics over every layout, learning curve,
  wall and CPU time, model path and the worker's ``host:pid``) as user attributes.
- **Dead workers.** A running trial sends a heartbeat; one whose worker was SIGKILLed or lost
  its machine is failed by the next worker that looks for work, once its grace period has
  passed, and re-queued (``RetryHeartbeatStaleTrialCallback``), so the others redo it. A
  worker with nothing left to take waits for the runs of the others instead of leaving, so
  a run retried after a death is always picked up.
- **Exactly once.** The worker that creates the study enqueues the grid and then marks the
  study as a grid; a worker that joins waits for the mark (and enqueues only points without
  a trial, or takes over if the creator died before marking). Should a point still get two
  live trials, only the lowest-numbered one runs: a worker that takes a trial first checks
  for a COMPLETE trial of its point, or a WAITING or RUNNING one with a lower number, and
  if there is one, prunes its own with ``duplicate_of`` set.
- **Resuming.** A run interrupted by Ctrl-C or SIGTERM is failed and re-queued at once (its
  checkpoint stays in this worker's ``OUT/runs/models``, so a rerun here resumes it). A run
  whose record file is already in this worker's ``OUT/runs`` with the same settings (say, a
  worker killed between writing it and telling the storage) is reported, not redone.
- **Results.** Every worker writes the tables and figures of all complete trials into its
  ``--out`` when the grid is done; ``--replot`` with ``--storage`` rebuilds them from the
  storage alone, on any machine.

The study remembers its preset: joining it with another preset (budget, grid, scenario,
hyperparameters, evaluation) is refused with the keys that differ. Needs Optuna, in the
``sb3-uav[tuning]`` extra: ``sb3_uav.benchmark.command`` imports this module only for
``--storage``.
"""

from __future__ import annotations

import copy
import json
import signal
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import optuna
import yaml
from optuna.storages import BaseStorage
from optuna.storages._heartbeat import BaseHeartbeat, get_heartbeat_thread, is_heartbeat_enabled
from optuna.trial import FrozenTrial, Trial, TrialState
from tqdm import tqdm

from sb3_uav.benchmark.preset import BenchmarkError, BenchmarkPreset, Job
from sb3_uav.benchmark.report import draw, write_tables
from sb3_uav.benchmark.runner import read_finished_run, run_job
from sb3_uav.files import write_text_atomic
from sb3_uav.progress import progress
from sb3_uav.tuning.objective import worker_id
from sb3_uav.tuning.storage import Heartbeat, make_storage
from sb3_uav.tuning.study import SETUP_ATTR, check_study_name, fail_stale_trials

__all__ = [
    "GRID_ATTR",
    "RUN_PARAM",
    "GridSummary",
    "grid_records",
    "grid_worker",
    "open_grid",
    "replot_from_storage",
    "requeue_failed",
    "stored_preset",
    "work_on_grid",
    "write_grid_outputs",
]

GRID_ATTR = "sb3_uav_benchmark"
"""Study user attribute: ``{"preset": name, "settings": preset.to_dict()}``."""

RUN_PARAM = "run"
"""The one parameter of a grid trial: the run's name (:attr:`Job.name`)."""

_LIVE = (TrialState.WAITING, TrialState.RUNNING)


@dataclass
class GridSummary:
    """What one worker did on a grid study.

    :param study: the study's name.
    :param runs: grid points of the preset.
    :param done_here: runs this worker completed (trained or reused from its ``--out``).
    :param duplicates: trials this worker pruned because another trial had its point.
    :param failed: ``{run name: error}`` of this worker's runs that raised.
    :param retried: trials of dead workers this worker failed and re-queued.
    :param complete: grid points complete in the study when this worker stopped.
    :param wall_seconds: wall time of the call.
    """

    study: str
    runs: int
    done_here: int
    duplicates: int
    failed: dict[str, str]
    retried: list[int]
    complete: int
    wall_seconds: float


def open_grid(
    preset: BenchmarkPreset, study_name: str, storage: BaseStorage, join_timeout: float = 60.0
) -> optuna.Study:
    """Create the grid study ``study_name`` of ``preset`` in ``storage``, or join it.

    The worker that creates the study enqueues one trial per grid point; a joining worker
    enqueues the points that have none (after a failed creation, or points added by
    nobody). Raises BenchmarkError if the study was made for another preset or is not a
    benchmark grid.

    :param preset: the benchmark's preset.
    :param study_name: the study (1-128 letters, digits, ``.``, ``_`` or ``-``).
    :param storage: from :func:`sb3_uav.tuning.storage.make_storage`.
    :param join_timeout: seconds a joining worker waits for the study's creator to finish
        enqueueing the grid before it enqueues the missing points itself.
    """
    try:
        check_study_name(study_name)
    except ValueError as error:
        raise BenchmarkError(f"--study-name: {error}") from None
    if not is_heartbeat_enabled(storage):
        raise BenchmarkError(
            "a benchmark grid needs a storage that tells dead workers by their heartbeat: "
            "sqlite:///FILE.db or postgresql://USER:PASSWORD@HOST/DB (a journal:/// storage "
            "keeps none)"
        )
    wanted = {"preset": preset.name, "settings": json.loads(json.dumps(preset.to_dict()))}
    try:
        study = optuna.create_study(study_name=study_name, storage=storage, direction="maximize")
    except optuna.exceptions.DuplicatedStudyError:
        study = optuna.load_study(study_name=study_name, storage=storage)
        stored = _grid_attr_of(study, join_timeout)
    else:
        # The creator enqueues the grid, then marks the study as a grid: a worker joining
        # meanwhile waits for the mark instead of enqueueing the grid a second time.
        stored = None
    if stored is not None and stored != wanted:
        old, new = stored.get("settings", {}), wanted["settings"]
        differing = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
        if stored.get("preset") != wanted["preset"]:
            differing.insert(0, "name")
        raise BenchmarkError(
            f"study {study_name!r} runs another grid (preset {stored.get('preset')!r}; "
            f"differing: {', '.join(differing)}): use its preset to join it, or another "
            "--study-name"
        )
    _enqueue(study, _points_without_trial(study, preset, ignore_failed=False))
    if stored is None:
        # Marked only once its grid is enqueued (see _grid_attr_of).
        study.set_user_attr(GRID_ATTR, wanted)
        with warnings.catch_warnings():
            # Experimental since Optuna 3.2; it names the value in plots and the dashboard.
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            study.set_metric_names(["held-out return"])
    return study


def _grid_attr_of(study: optuna.Study, timeout: float) -> dict[str, Any] | None:
    """The grid mark of an existing study, waiting up to ``timeout`` seconds for its creator
    to finish enqueueing; None if it never came (the creator died: this worker takes over).
    BenchmarkError for a study that is not a grid."""
    deadline = time.monotonic() + timeout
    while True:
        attrs = study.user_attrs
        if GRID_ATTR in attrs:
            return attrs[GRID_ATTR]
        trials = study.get_trials(deepcopy=False)
        if SETUP_ATTR in attrs or any(_point_of(t) is None for t in trials):
            raise BenchmarkError(
                f"study {study.study_name!r} is not a benchmark grid (a tuning study?): use "
                "another --study-name"
            )
        if time.monotonic() >= deadline:
            return None
        time.sleep(0.2)


def work_on_grid(
    study: optuna.Study,
    preset: BenchmarkPreset,
    out: str | Path,
    device: str = "cpu",
    progress_bar: bool = True,
    poll_seconds: float = 5.0,
    write_outputs: bool = True,
) -> GridSummary:
    """Run grid points of ``study`` until none is waiting or running; write the outputs.

    :param study: from :func:`open_grid`.
    :param preset: the study's preset.
    :param out: this worker's output folder (models, checkpoints, run records, tables).
    :param device: torch device of the learners.
    :param progress_bar: show the grid's progress over all workers.
    :param poll_seconds: seconds between looks at the storage while other workers run.
    :param write_outputs: at the end write the tables and figures of the whole grid into
        ``out`` (:func:`write_grid_outputs`); off for the workers of one ``--jobs`` call,
        whose parent writes them once.
    """
    start = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    jobs = {job.name: job for job in preset.jobs()}
    summary = GridSummary(study.study_name, len(jobs), 0, 0, {}, [], 0, 0.0)
    bar = progress(total=len(jobs), desc="grid points (all workers)", disable=not progress_bar)
    waiting_said = False
    try:
        while True:
            summary.retried += [t.number for t in fail_stale_trials(study, retry=True)]
            bar.n = len(_complete_points(study))
            bar.refresh()
            trial = _take_waiting_trial(study)
            if trial is None:
                running = study.get_trials(deepcopy=False, states=(TrialState.RUNNING,))
                if not running:
                    break
                if not waiting_said:
                    tqdm.write(f"waiting for {len(running)} run(s) of other workers")
                    waiting_said = True
                time.sleep(poll_seconds)
                continue
            waiting_said = False
            name = trial.suggest_categorical(RUN_PARAM, list(jobs))
            trial.set_user_attr("worker", worker_id())
            duplicate = _earlier_trial_of(study, trial.number, name)
            if duplicate is not None:
                trial.set_user_attr("duplicate_of", duplicate)
                study.tell(trial, state=TrialState.PRUNED)
                summary.duplicates += 1
                continue
            bar.set_postfix_str(name)
            _run_trial(study, trial, preset, jobs[name], out, device, summary)
    finally:
        bar.close()
    summary.complete = len(_complete_points(study))
    summary.wall_seconds = time.perf_counter() - start
    if write_outputs:
        write_grid_outputs(grid_records(study, preset), preset, out)
    return summary


def requeue_failed(study: optuna.Study, preset: BenchmarkPreset) -> list[str]:
    """Enqueue the grid points whose every trial failed (a run that raised, or a dead
    worker's run past its retries); return their names."""
    return _enqueue(study, _points_without_trial(study, preset, ignore_failed=True))


def grid_worker(
    storage_url: str,
    heartbeat: Heartbeat,
    study_name: str,
    preset: BenchmarkPreset,
    out: str | Path,
    device: str = "cpu",
) -> GridSummary:
    """One worker process of ``sb3-uav benchmark --storage ... --jobs K``: joins the study
    and works on it on one torch thread, without progress bar or outputs.

    :param storage_url: the ``--storage`` URL.
    :param heartbeat: the storage's heartbeat settings.
    :param study_name: the grid study (made by the parent with :func:`open_grid`).
    :param preset: its preset.
    :param out: the output folder shared with the parent.
    :param device: torch device of the learners.
    """
    import torch

    # K workers on K cores: one thread each avoids oversubscription.
    torch.set_num_threads(1)
    storage = make_storage(storage_url, heartbeat)
    study = optuna.load_study(study_name=study_name, storage=storage)
    return work_on_grid(study, preset, out, device, progress_bar=False, write_outputs=False)


def write_grid_outputs(
    records: list[dict[str, Any]], preset: BenchmarkPreset, out: str | Path
) -> None:
    """Write ``preset.yaml``, the CSV tables and, with a complete run, the figures and
    ``table.md`` of a grid's run records (:func:`grid_records`) into ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(
        out / "preset.yaml",
        yaml.safe_dump({"name": preset.name, **preset.to_dict()}, sort_keys=False),
    )
    write_tables(records, preset, out)
    if records:
        draw(out)


def grid_records(study: optuna.Study, preset: BenchmarkPreset) -> list[dict[str, Any]]:
    """The run records of the complete trials of grid study ``study``, in ``preset``'s order."""
    records = {
        t.user_attrs["run"]: t.user_attrs["record"]
        for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
        if "record" in t.user_attrs
    }
    return [records[job.name] for job in preset.jobs() if job.name in records]


def stored_preset(study: optuna.Study) -> BenchmarkPreset:
    """The preset a grid study was created for; BenchmarkError if it is not a grid."""
    stored = study.user_attrs.get(GRID_ATTR)
    if stored is None:
        raise BenchmarkError(f"study {study.study_name!r} is not a benchmark grid")
    return BenchmarkPreset.from_dict(stored["preset"], copy.deepcopy(stored["settings"]))


def replot_from_storage(study_name: str, storage: BaseStorage, out: str | Path) -> int:
    """Write the tables and figures of grid study ``study_name`` into ``out`` from the storage
    alone; return the number of complete runs.

    :param study_name: the grid study.
    :param storage: its storage.
    :param out: the output folder (created).
    """
    try:
        study = optuna.load_study(study_name=study_name, storage=storage)
    except KeyError:
        raise BenchmarkError(f"no study {study_name!r} in this storage") from None
    preset = stored_preset(study)
    records = grid_records(study, preset)
    if not records:
        raise BenchmarkError(f"study {study_name!r} has no complete run yet")
    write_grid_outputs(records, preset, out)
    return len(records)


def _run_trial(
    study: optuna.Study,
    trial: Trial,
    preset: BenchmarkPreset,
    job: Job,
    out: Path,
    device: str,
    summary: GridSummary,
) -> None:
    with get_heartbeat_thread(trial._trial_id, study._storage):
        try:
            record = read_finished_run(preset, job, out)
            reused = record is not None
            if record is None:
                record = run_job(preset, job, out, device)
        except KeyboardInterrupt as interrupt:
            # Give the run back at once (not after a grace period): another worker, or a
            # rerun of this one from its checkpoint, takes it.
            study.tell(trial, state=TrialState.FAIL)
            _enqueue(study, [job.name])
            signum = getattr(interrupt, "signum", signal.SIGINT)
            tqdm.write(f"{job.name}: interrupted ({signal.Signals(signum).name}), re-queued")
            raise
        except Exception as error:  # one bad run must not stop the grid
            message = f"{type(error).__name__}: {error}"
            trial.set_user_attr("error", message)
            study.tell(trial, state=TrialState.FAIL)
            summary.failed[job.name] = message
            return
        trial.set_user_attr("record", record)
        trial.set_user_attr("reused", reused)
        for key in ("train_seconds", "train_cpu_seconds", "wall_seconds", "model"):
            trial.set_user_attr(key, record.get(key))
        value = record["evaluation"]["summary"]["episode_return"]["mean"]
        try:
            study.tell(trial, value)
        except optuna.exceptions.UpdateFinishedTrialError:
            # Another worker took this trial for dead (no heartbeat for its grace period) and
            # re-queued it; the retry finds this worker's record file if it shares --out.
            tqdm.write(f"{job.name}: finished after it was declared dead and re-queued")
            return
    summary.done_here += 1


def _take_waiting_trial(study: optuna.Study) -> Trial | None:
    """A WAITING trial set RUNNING by this worker, or None if none is left."""
    storage = study._storage
    waiting = storage.get_all_trials(study._study_id, deepcopy=False, states=(TrialState.WAITING,))
    for frozen in waiting:
        try:
            # The storage changes WAITING to RUNNING for one caller only; the others get False.
            if storage.set_trial_state_values(frozen._trial_id, state=TrialState.RUNNING):
                # A running trial without any heartbeat is never found stale: record one at
                # once, so a worker dying before its heartbeat thread starts is still seen.
                assert isinstance(storage, BaseHeartbeat)  # as create_or_join_grid checks
                storage.record_heartbeat(frozen._trial_id)
                return Trial(study, frozen._trial_id)
        except optuna.exceptions.UpdateFinishedTrialError:
            continue
    return None


def _earlier_trial_of(study: optuna.Study, number: int, name: str) -> int | None:
    """The number of a trial of point ``name`` that wins over trial ``number``: a complete
    one, or a waiting or running one with a lower number; None if trial ``number`` runs it."""
    for other in study.get_trials(deepcopy=False):
        if other.number == number or _point_of(other) != name:
            continue
        if other.state == TrialState.COMPLETE:
            return other.number
        if other.state in _LIVE and other.number < number:
            return other.number
    return None


def _complete_points(study: optuna.Study) -> set[str | None]:
    return {_point_of(t) for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))}


def _enqueue(study: optuna.Study, names: list[str]) -> list[str]:
    """Enqueue one trial for each grid point of ``names``; return ``names``."""
    for name in names:
        study.enqueue_trial({RUN_PARAM: name}, user_attrs={"run": name})
    return names


def _points_without_trial(
    study: optuna.Study, preset: BenchmarkPreset, ignore_failed: bool
) -> list[str]:
    """``preset``'s grid points with no trial (with ``ignore_failed``: no trial that is not
    FAIL); a duplicate pruned in favour of another trial does not count."""
    taken = {
        _point_of(t)
        for t in study.get_trials(deepcopy=False)
        if not (ignore_failed and t.state == TrialState.FAIL)
        and not (t.state == TrialState.PRUNED and "duplicate_of" in t.user_attrs)
    }
    return [job.name for job in preset.jobs() if job.name not in taken]


def _point_of(trial: FrozenTrial) -> str | None:
    return trial.params.get(RUN_PARAM) or _fixed_run(trial)


def _fixed_run(trial: FrozenTrial) -> str | None:
    # A waiting trial has no params yet: its point is in the enqueued fixed parameters.
    return trial.system_attrs.get("fixed_params", {}).get(RUN_PARAM)
