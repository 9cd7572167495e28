"""The checks before a benchmark's first run: every run of a preset as it will start
(:func:`check_runs`), and a finished run's file reused only with the preset's settings
(:func:`read_finished_run`).

``run_benchmark`` (``sb3_uav.benchmark.runner``) checks a preset here before any run starts,
from Python as from ``sb3-uav benchmark``, which checks it once, before it locks ``--out``.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path
from typing import TYPE_CHECKING

from sb3_uav.benchmark.preset import BenchmarkError, BenchmarkPreset, Job
from sb3_uav.benchmark.trained import differing, load_trained

if TYPE_CHECKING:
    from sb3_uav.analysis.methods import Method
    from sb3_uav.training.run import TrainingRun

__all__ = ["check_runs", "job_model", "read_finished_run", "run_path"]


def run_path(out: str | Path, job: Job) -> Path:
    """The result file of a finished ``job``."""
    return Path(out) / "runs" / f"{job.name}.json"


def read_finished_run(preset: BenchmarkPreset, job: Job, out: str | Path) -> dict | None:
    """The record of ``job``'s finished run in ``out``, or None if it has not finished there.

    Raises BenchmarkError if that run was made with other settings (budget, scenario,
    hyperparameters, evaluation) than ``preset`` gives it: results of different settings are
    never mixed.

    :param preset: the benchmark's preset.
    :param job: the run.
    :param out: the output folder.
    """
    path = run_path(out, job)
    if not path.exists():
        return None
    record = json.loads(path.read_text(encoding="utf-8"))
    expected = preset.settings(job)
    found = record.get("settings", {})
    if found != expected:
        changed = ", ".join(differing(expected, found))
        raise BenchmarkError(
            f"{path} was made with other settings than preset {preset.name!r} (differing: "
            f"{changed}); use another --out folder, or delete that file to redo the run"
        )
    return record


def job_model(preset: BenchmarkPreset, job: Job) -> Method:
    """The trained model of a ``"model"`` job (:func:`sb3_uav.benchmark.trained.load_trained`:
    resolved and checked against the job's scenario); BenchmarkError naming the job's
    ``models`` entry, lambda and seed.

    :param preset: the benchmark's preset.
    :param job: a job of kind ``"model"``.
    """
    try:
        return load_trained(preset.model_file(job), preset.config(job.aoi_weight))
    except ValueError as error:
        raise BenchmarkError(
            f"models.{job.method} at lambda {job.aoi_weight:g}, seed {job.seed}: {error}"
        ) from None


def check_runs(preset: BenchmarkPreset, out: str | Path | None = None) -> list[str]:
    """Check every run of ``preset`` as it will start, before any starts; return the notes
    to print at the start (each one line, without ``note:``).

    - a learner: its run as ``train`` builds it (``sb3_uav.training.run.TrainingRun``: the
      learner's hyperparameters through ``sb3_uav.learners.hyperparam_checks``, the
      ``imitation`` and ``action_noise`` sections), then its model, built once without the
      warm start's cloning, with the teacher of the TD3+BC term checked on it (what only a
      built model tells: that teacher's view, the extractor's counts, an allocation too
      large). A learner's runs differ only by lambda and seed, which change none of this,
      so each learner is checked once;
    - a trained model of ``models``: every job's file (:func:`job_model`), but those of
      the runs already finished in ``out``.

    The notes: the budget leaves fewer than two learning-curve points (Fig. 3 draws no
    curve), or ends before the first gradient step.

    :param preset: the benchmark's preset.
    :param out: the output folder whose finished runs are reused (None: none, a grid's).
    :raises BenchmarkError: naming the learner or model file and what is wrong.
    """
    from sb3_uav.training.budget import plan_budget

    runs = {method: _checked_run(preset, method) for method in preset.learners}
    for job in preset.jobs():
        if job.kind != "model" or _finished(preset, job, out):
            continue
        job_model(preset, job)
    plans = {method: plan_budget(run) for method, run in runs.items()}
    notes = [
        f"{method}: no gradient step within the budget (the first comes after learning_starts, "
        f"{plan.learning_starts:,} env steps, and a whole rollout of {plan.rollout:,}): its "
        "runs score an untrained network; give more --episodes or a lower "
        "learning_starts_env_steps"
        for method, plan in plans.items()
        if plan.first_update is None
    ]
    every = preset.curve_every_env_steps
    if plans:
        # The curve's evaluations fall every whole vector step of the env copies.
        interval = max(every // preset.n_envs, 1) * preset.n_envs
        trained = min(plan.trained for plan in plans.values())
        points = trained // interval if every > 0 else 0
        if points < 2:
            half = trained // 2 // preset.n_envs * preset.n_envs
            spacing = f"one every {interval:,} env steps" if every > 0 else "curve_every 0, none"
            notes.append(
                f"{points or 'no'} learning-curve point{'' if points == 1 else 's'} per learner "
                f"run ({spacing} in a budget of {trained:,}): Fig. 3 needs two for a curve; "
                + (f"--curve-every {half} gives two" if half else "a larger budget gives two")
            )
    return notes


def _finished(preset: BenchmarkPreset, job: Job, out: str | Path | None) -> bool:
    """Whether ``job`` has finished in ``out`` (one of other settings has not: the runner
    refuses it, naming the file)."""
    try:
        return out is not None and read_finished_run(preset, job, out) is not None
    except BenchmarkError:
        return False


def _checked_run(preset: BenchmarkPreset, method: str) -> TrainingRun:
    """The run of learner ``method`` at the preset's first lambda and seed, its model built
    once (see :func:`check_runs`); BenchmarkError naming the learner if either fails."""
    from stable_baselines3 import TD3

    from sb3_uav.learners.factory import make_model
    from sb3_uav.training.run import TrainingRun

    try:
        run = TrainingRun(
            algo=method,
            config=preset.config(preset.aoi_weights[0]),
            env_steps=preset.env_steps,
            seed=preset.seeds[0],
            n_envs=preset.n_envs,
            hyperparams=preset.learner_hyperparams(method),
            eval_freq=preset.curve_every_env_steps,
            eval_episodes=preset.curve_episodes,
        )
    except (TypeError, ValueError) as error:
        raise BenchmarkError(f"learner {method}: {error}") from None
    hyperparams = {k: v for k, v in run.model_hyperparams.items() if k != "imitation"}
    try:
        # SB3's warnings come again when the run builds the model.
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            model = make_model(
                method,
                config=run.config,
                n_envs=run.n_envs,
                seed=run.seed,
                hyperparams=hyperparams,
                verbose=0,
            )
            # Every learner with an imitation section is a TD3 (DDPG is one); others refused.
            if run.imitation is not None and isinstance(model, TD3):
                from sb3_uav.imitation import frozen_copy, keep_teacher_in_objective

                clone = frozen_copy(model.policy.actor) if run.imitation.keeps_clone else None
                keep_teacher_in_objective(model, run.config, run.imitation, clone)
    except (MemoryError, OverflowError, RuntimeError, TypeError, ValueError) as error:
        message = str(error).strip().splitlines()[0] if str(error).strip() else ""
        raise BenchmarkError(
            f"learner {method}: its model cannot be built: {type(error).__name__}: {message}"
        ) from None
    return run
