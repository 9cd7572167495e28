"""Benchmark runs: one (method, lambda, seed) job at a time, resumable, in worker processes.

:func:`run_job` trains a learner with :func:`sb3_uav.training.trainer.train` (whose held-out
evaluation hook gives the learning-curve points, with the CPU seconds spent so far) or takes
a heuristic, evaluates it with :func:`sb3_uav.evaluation.evaluate_on_heldout` on the preset's
held-out layouts and writes ``OUT/runs/<method>_lam<lambda>_seed<seed>.json``
(:func:`run_path`). A finished run is never redone, so a crashed or interrupted benchmark
resumes where it stopped (a learner with mid-run checkpoints resumes from its newest one).
:func:`run_benchmark` checks every run of a preset (:mod:`sb3_uav.benchmark.checks`), then runs
every unfinished job, in this process or in ``jobs`` spawned processes on one torch thread
each, then writes the tables and figures (:mod:`sb3_uav.benchmark.report`).
"""

from __future__ import annotations

import json
import logging
import multiprocessing
import shutil
import time
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import yaml

from sb3_uav.analysis.methods import resolve_heuristic
from sb3_uav.benchmark.checks import check_runs, job_model, read_finished_run, run_path
from sb3_uav.benchmark.preset import BenchmarkError, BenchmarkPreset, Job
from sb3_uav.benchmark.report import draw, read_invocations, write_tables
from sb3_uav.benchmark.workers import init_worker, run_in_worker, workers_stop_with_this_process
from sb3_uav.cli_args import DEFAULT_TORCH_THREADS, VALIDATION_EVAL_SEED
from sb3_uav.evaluation import METRICS, PredictsActions, SeesState, evaluate_on_heldout
from sb3_uav.files import write_text_atomic
from sb3_uav.progress import progress

__all__ = ["BenchmarkSummary", "read_finished_run", "run_benchmark", "run_job", "run_path"]

logger = logging.getLogger(__name__)

# Seconds per run of the quick preset, measured on the idle 2-core machine: only used to
# start the longest runs first, which shortens the total wall time with several jobs.
_RELATIVE_COST = {
    "cadtc": 95,
    "cadtc-nosc": 94,
    "matd3": 83,
    "maddpg": 77,
    "td3": 32,
    "ddpg": 30,
}


def run_job(preset: BenchmarkPreset, job: Job, out: str | Path, device: str = "cpu") -> dict:
    """Train (learners) and evaluate one run; write and return its record.

    The record goes to :func:`run_path` atomically (temporary file, then rename), so a run
    file exists only for a finished run. Mid-run checkpoints are deleted at the end.

    :param preset: the benchmark's preset.
    :param job: the run.
    :param out: the output folder.
    :param device: torch device of the learners.
    """
    from sb3_uav.training.resume import ResumePlan
    from sb3_uav.training.run import TrainingRun
    from sb3_uav.training.trainer import train

    out = Path(out)
    runs = out / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    config = preset.config(job.aoi_weight)
    per_step = preset.timesteps_per_env_step(job.method)
    curve: list[dict[str, Any]] = []
    start = time.perf_counter()
    start_cpu = time.process_time()
    cpu_before = 0.0
    policy: PredictsActions | SeesState
    if job.kind == "learner":
        run = TrainingRun(
            algo=job.method,
            config=config,
            env_steps=preset.env_steps,
            seed=job.seed,
            n_envs=preset.n_envs,
            hyperparams=preset.learner_hyperparams(job.method),
            out=runs / "models" / job.name,
            tensorboard_log=str(out / "tensorboard") if preset.tensorboard else None,
            # 0: no periodic checkpoints (SIGTERM still makes each learner write one).
            checkpoint_freq=preset.checkpoint_every_env_steps,
            eval_freq=preset.curve_every_env_steps,
            eval_episodes=preset.curve_episodes,
            # The curve's evaluations choose NAME_best.zip: on validation layouts; the
            # result below is scored on the preset's (test) ones.
            eval_seed=VALIDATION_EVAL_SEED,
            device=device,
        )
        curve_file = runs / f"{job.name}.curve.jsonl"
        plan = ResumePlan.decide(run, resume=True)
        _keep_curve_up_to_checkpoint(curve_file, run, plan)
        # CPU seconds of this process (one torch thread per worker) plus, for a resumed run,
        # those its earlier part had spent up to the checkpoint it resumes from (recorded
        # there; a checkpoint of an older sb3-uav has no record: up to its last curve point).
        cpu_before = 0.0
        if plan.start is not None:
            recorded = plan.start.cpu_seconds
            if recorded is None:
                kept = _read_curve(curve_file)
                recorded = float(kept[-1].get("cpu_seconds", 0.0)) if kept else 0.0
            cpu_before = recorded

        def record_point(num_timesteps: int, result: Any) -> bool:
            point = {
                "timesteps": int(num_timesteps),
                "cpu_seconds": cpu_before + time.process_time() - start_cpu,
                "summary": result.summary(),
            }
            with open(curve_file, "a", encoding="utf-8") as handle:
                handle.write(json.dumps(point) + "\n")
            return True

        model = train(run, progress_bar=False, on_eval=record_point, plan=plan)
        curve = _read_curve(curve_file)
        policy = model
        model_file: str | None = str(run.model_path.relative_to(out))
    elif job.kind == "model":
        policy = job_model(preset, job).policy
        model_file = str(preset.model_file(job))
    else:
        policy = resolve_heuristic(job.method, config, seed=job.seed).policy
        model_file = None
    train_seconds = time.perf_counter() - start
    train_cpu_seconds = cpu_before + time.process_time() - start_cpu
    result = evaluate_on_heldout(
        policy,
        config,
        n_episodes=preset.eval_episodes,
        seed=preset.eval_seed,
    )
    eval_seconds = time.perf_counter() - start - train_seconds
    record = {
        **asdict(job),
        "name": job.name,
        "settings": preset.settings(job),
        "env_steps": preset.env_steps if job.kind == "learner" else 0,
        "timesteps": preset.env_steps * per_step if job.kind == "learner" else 0,
        "timesteps_per_env_step": per_step,
        "train_seconds": train_seconds,
        "train_cpu_seconds": train_cpu_seconds,
        "eval_seconds": eval_seconds,
        "wall_seconds": train_seconds + eval_seconds,
        "model": model_file,
        "evaluation": {
            "summary": result.summary(),
            "episodes": {name: getattr(result, name).tolist() for name in METRICS},
        },
        "curve": curve,
    }
    path = run_path(out, job)
    write_text_atomic(path, json.dumps(record, indent=1))
    if job.kind == "learner":
        # Replay-buffer checkpoints are large and only serve an unfinished run.
        shutil.rmtree(run.checkpoint_dir, ignore_errors=True)
        (runs / f"{job.name}.curve.jsonl").unlink(missing_ok=True)
    return record


def _keep_curve_up_to_checkpoint(curve_file: Path, run: Any, plan: Any = None) -> int | None:
    """Drop curve points a restarted run will evaluate again (all of them without a
    checkpoint to resume from, else those after the checkpoint's step); return the steps of
    the checkpoint (or finished model) the run resumes from, None if it starts afresh.

    :param plan: the run's resume plan (``sb3_uav.training.resume.ResumePlan``); None:
        decided here.
    """
    from sb3_uav.training.resume import ResumePlan

    plan = plan if plan is not None else ResumePlan.decide(run, resume=True)
    steps = plan.start.timesteps if plan.start is not None else None
    if not curve_file.exists():
        return steps
    if steps is None:
        curve_file.unlink()
        return None
    kept = [p for p in _read_curve(curve_file) if p["timesteps"] <= steps]
    write_text_atomic(curve_file, "".join(json.dumps(p) + "\n" for p in kept))
    return steps


def _read_curve(curve_file: Path) -> list[dict[str, Any]]:
    if not curve_file.exists():
        return []
    points: dict[int, dict[str, Any]] = {}
    for line in curve_file.read_text(encoding="utf-8").splitlines():
        if line.strip():
            point = json.loads(line)
            points[point["timesteps"]] = point
    return [points[steps] for steps in sorted(points)]


def _init_worker(torch_threads: int = DEFAULT_TORCH_THREADS) -> None:
    from sb3_uav.cli_args import set_torch_threads

    # SIGTERM passed on by the parent stops this worker (a learner checkpoints first).
    init_worker()

    # K workers on K cores: one thread each (the default) avoids oversubscription.
    set_torch_threads(torch_threads)


@dataclass
class BenchmarkSummary:
    """What one ``run_benchmark`` call did.

    :param preset: the preset's name.
    :param jobs: worker processes.
    :param runs: runs in the preset.
    :param trained: runs done by this call.
    :param skipped: finished runs found and reused.
    :param failed: ``{run name: error}`` of the runs that raised.
    :param wall_seconds: wall time of the call.
    """

    preset: str
    jobs: int
    runs: int
    trained: int
    skipped: int
    failed: dict[str, str]
    wall_seconds: float


def run_benchmark(
    preset: BenchmarkPreset,
    out: str | Path,
    jobs: int = 1,
    progress_bar: bool = True,
    device: str = "cpu",
    torch_threads: int = DEFAULT_TORCH_THREADS,
    check: bool = True,
) -> BenchmarkSummary:
    """Run every unfinished run of ``preset`` into ``out`` and write all outputs.

    Every run is checked before the first starts (``sb3_uav.benchmark.checks.check_runs``):
    one that could not run raises BenchmarkError before anything is written, and the notes of
    the check (too few learning-curve points, no gradient step) are logged as warnings.
    A run whose file exists is skipped; if that file was made with other settings (budget,
    scenario, hyperparameters, evaluation) BenchmarkError is raised before anything runs, so
    results of different settings are never mixed. With ``jobs == 1`` the runs execute in this
    process (on ``torch_threads`` torch threads, restored afterwards), else in ``jobs`` spawned
    processes of ``torch_threads`` threads each.

    :param preset: what to run.
    :param out: the output folder.
    :param jobs: runs at once (>= 1).
    :param progress_bar: show a progress bar over the runs.
    :param device: torch device of the learners.
    :param torch_threads: torch CPU threads per process (``--torch-threads``, default 1).
    :param check: check the runs first; False for a caller that has just checked them
        (``sb3-uav benchmark`` does, before it locks ``--out`` and prints the notes).
    """
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise BenchmarkError(f"jobs must be an integer >= 1, got {jobs!r}")
    out = Path(out)
    for note in check_runs(preset, out) if check else []:
        logger.warning(note)
    start = time.perf_counter()
    all_jobs = preset.jobs()
    pending = [job for job in all_jobs if read_finished_run(preset, job, out) is None]
    pending.sort(key=lambda job: -_RELATIVE_COST.get(job.method, 0))
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(
        out / "preset.yaml",
        yaml.safe_dump({"name": preset.name, **preset.to_dict()}, sort_keys=False),
    )
    failed: dict[str, str] = {}
    bar = progress(total=len(pending), desc="benchmark runs", unit="run", disable=not progress_bar)
    try:
        if jobs == 1:
            import torch

            threads = torch.get_num_threads()
            torch.set_num_threads(torch_threads)
            try:
                for job in pending:
                    try:
                        run_job(preset, job, out, device)
                    except Exception as error:  # one bad run must not stop the others
                        failed[job.name] = f"{type(error).__name__}: {error}"
                    bar.set_postfix_str(job.name)
                    bar.update(1)
            finally:
                torch.set_num_threads(threads)
        else:
            context = multiprocessing.get_context("spawn")
            with (
                ProcessPoolExecutor(
                    jobs, mp_context=context, initializer=_init_worker, initargs=(torch_threads,)
                ) as pool,
                workers_stop_with_this_process(pool),
            ):
                futures: dict[Future, Job] = {
                    pool.submit(run_in_worker, run_job, preset, job, out, device): job
                    for job in pending
                }
                for future in as_completed(futures):
                    job = futures[future]
                    exception = future.exception()
                    if exception is not None:
                        failed[job.name] = f"{type(exception).__name__}: {exception}"
                    bar.set_postfix_str(job.name)
                    bar.update(1)
    finally:
        bar.close()
    summary = BenchmarkSummary(
        preset=preset.name,
        jobs=jobs,
        runs=len(all_jobs),
        trained=len(pending) - len(failed),
        skipped=len(all_jobs) - len(pending),
        failed=failed,
        wall_seconds=time.perf_counter() - start,
    )
    if pending:
        # A call that only reused finished runs adds nothing to the record of the work done.
        invocations = [*read_invocations(out), asdict(summary)]
        write_text_atomic(out / "summary.json", json.dumps({"invocations": invocations}, indent=1))
    records = [
        json.loads(run_path(out, job).read_text(encoding="utf-8"))
        for job in all_jobs
        if run_path(out, job).exists()
    ]
    write_tables(records, preset, out)
    if records:
        draw(out)
    return summary
