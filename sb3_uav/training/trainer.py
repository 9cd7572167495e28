"""Training a learner end to end: env, model, callbacks, checkpoints, outputs.

``train(...)`` is what ``sb3-uav train`` runs. For ``--out models/NAME`` it writes
``models/NAME.zip`` (the final model), ``models/NAME.yaml`` (the full resolved run
configuration: learner, scenario, hyperparameters, seed, budget) and
``models/NAME_checkpoints/`` (periodic model + replay-buffer + env-RNG checkpoints). What a
run starts from (fresh, a checkpoint, the final model, or nothing to do) is decided once by
:class:`sb3_uav.training.resume.ResumePlan`, which ``train`` carries out; an interrupt
(Ctrl-C or SIGTERM) writes a checkpoint before stopping.
"""

from __future__ import annotations

import logging
import signal
import tempfile
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import torch as th
import yaml
from stable_baselines3 import TD3
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.vec_env import VecEnv

from sb3_uav.evaluation import EvaluationResult
from sb3_uav.files import OutputLock, OutputLocked, write_text_atomic, write_with
from sb3_uav.learners.factory import build_checked_model
from sb3_uav.learners.model_zip import read_clone
from sb3_uav.training.budget import plan_budget
from sb3_uav.training.callbacks import (
    DivergenceGuard,
    EnvStepProgressBar,
    EvaluationPrinter,
    StopOnSignal,
    TrainingDiverged,
    UAVEvalCallback,
    UAVMetricsCallback,
)
from sb3_uav.training.checkpoints import RUN_ID_KEY, SafeCheckpointCallback
from sb3_uav.training.resume import ResumePlan
from sb3_uav.training.run import RunSetupError, TrainingRun
from sb3_uav.training.run_logging import EnvStepAxis, RunConfigCallback
from sb3_uav.vec_env import make_vec_env

logger = logging.getLogger(__name__)
"""The run's own lines (its warm start, its budget); what a resume decides and loads goes to
``sb3_uav.training.resume``'s logger."""


class TrainingInterrupted(KeyboardInterrupt):
    """Ctrl-C or SIGTERM stopped :func:`train`, which wrote a checkpoint first.

    :param signum: the signal (``signal.SIGINT`` for Ctrl-C).
    :param checkpoint: the checkpoint written (also with periodic checkpoints off).
    """

    def __init__(self, signum: int, checkpoint: Path) -> None:
        self.signum = int(signum)
        self.checkpoint = checkpoint
        super().__init__(f"{signal.Signals(self.signum).name}: checkpoint {checkpoint}")


def build_model(run: TrainingRun, env: VecEnv, progress_bar: bool = False) -> BaseAlgorithm:
    """A fresh model of ``run``'s learner with its resolved hyperparameters, the model
    :func:`sb3_uav.learners.factory.make_model` (what a Python user builds) makes of them,
    warm-started when they have an ``imitation`` section (``progress_bar``: show that step's
    bars). The run checked its hyperparameters on construction, so they are not checked again
    (:func:`~sb3_uav.learners.factory.build_checked_model`)."""
    model = build_checked_model(
        run.learner,
        env,
        run.config,
        run.n_envs,
        run.seed,
        {
            # The specs the run parsed, not their mappings: nothing parses them again.
            **run.model_hyperparams,
            "tensorboard_log": run.tensorboard_log,
            "device": run.device,
            "verbose": 0,
        },
        progress_bar=progress_bar,
    )
    imitation = getattr(model, "imitation_result", None)
    if imitation is not None:
        logger.info(
            f"{run.name}: actor warm-started by imitation of {imitation.spec.teacher!r} "
            f"({imitation.samples} samples, final MSE {imitation.final_loss:.4f}, "
            f"{imitation.cpu_seconds:.0f} CPU-s)"
        )
    return model


def train(
    run: TrainingRun,
    resume: bool = False,
    progress_bar: bool = True,
    extra_callbacks: list[BaseCallback] | None = None,
    on_eval: Callable[[int, EvaluationResult], bool] | None = None,
    resume_without_buffer: bool = False,
    overwrite: bool = False,
    trust_model: bool = False,
    plan: ResumePlan | None = None,
) -> BaseAlgorithm:
    """Train ``run`` (resuming it if ``resume``); return the model.

    **One writer, one run per output.** The outputs of ``run.out`` are locked for the whole
    call (:class:`sb3_uav.files.OutputLock`): a second process training to the same ``--out``
    is refused at once, naming the first one's PID. A fresh run (not ``resume``) to an
    ``--out`` that holds another run's files (``NAME.zip``, ``NAME.yaml``, ``NAME_best.zip``,
    checkpoints) raises :class:`RunSetupError` unless ``overwrite``, which removes them all
    first, so the folder never mixes two runs. Each fresh run gets a run id, recorded in
    ``NAME.yaml`` and in each of its checkpoints; a resume uses only its own run's.
    Every output is written atomically (:func:`sb3_uav.files.atomic_write`).

    **Resume.** What the run starts from is decided once, from its files, by
    :meth:`ResumePlan.decide <sb3_uav.training.resume.ResumePlan.decide>`: the recorded
    configuration (``NAME.yaml``) is the truth (a setting of ``run`` that differs from it
    raises :class:`RunSetupError` listing each difference, except those of
    :data:`RESUMABLE_SETTINGS`, logged, then recorded); the run continues from its newest
    checkpoint that loads (newer ones that do not, e.g. truncated, are skipped with a warning
    saying why; one without its replay buffer is refused unless ``resume_without_buffer``),
    or from its final model when that is newer and the learner on-policy; a final model of
    the budget is returned as it is. A resumed run is statistically the same as an
    uninterrupted one: the env's layout generator continues from its state saved in the
    checkpoint, and torch/numpy are reseeded from ``(seed, checkpoint steps)``, so no layout
    or exploration noise of the run's start is replayed (it is not bit-identical: an episode
    in progress at the checkpoint restarts with a fresh layout). With nothing to continue,
    training starts from scratch (logged).

    **The best model.** ``NAME_best.zip`` (the best held-out return so far) and its record
    ``NAME_best.json`` (that return, its env steps, the run id) survive every resume: a
    resumed run starts from the recorded best
    (:meth:`~sb3_uav.training.resume.ResumePlan.best_so_far`), so an evaluation replaces the
    model only when it beats it, and ``on_eval`` (an
    :class:`~sb3_uav.training.callbacks.EvaluationPrinter`) prints the run's true best.

    **Interrupts.** Ctrl-C, and SIGTERM (what schedulers send) while training in the main
    thread, write a checkpoint (also with periodic checkpoints off) and raise
    :class:`TrainingInterrupted` (a KeyboardInterrupt).

    :param run: what to train.
    :param resume: continue the run ``run.out`` holds.
    :param progress_bar: show a progress bar in env steps.
    :param extra_callbacks: more callbacks (e.g. an Optuna pruning one).
    :param on_eval: the held-out evaluation's ``on_result`` hook, called with
        ``(num_timesteps, result)`` after each evaluation; returning False stops training
        (how an Optuna trial reports and gets pruned).
    :param resume_without_buffer: resume a checkpoint whose replay buffer is missing with an
        empty buffer (``--resume-without-buffer``) instead of refusing it.
    :param overwrite: a fresh run replaces the files of an earlier run to the same ``out``
        (``--overwrite``); without it, such files make it refuse to start.
    :param trust_model: load the checkpoint (or finished model) zips the SB3 way,
        unpickling their data, which runs code from the files (``--trust-model``); by
        default what SB3 pickles in them is rebuilt from the run's record
        (:func:`sb3_uav.learners.model_files.load_sb3_model`).
    :param plan: the plan decided for ``run`` already (``ResumePlan.decide``, by a caller
        that needs to know it first, e.g. the benchmark's curve), instead of ``resume``,
        ``overwrite`` and ``resume_without_buffer``; None: decided here, once the outputs
        are locked.
    """
    if plan is not None and (resume or overwrite or resume_without_buffer):
        raise ValueError("give train a plan or resume/overwrite/resume_without_buffer, not both")
    if plan is not None and plan.run != run:
        raise ValueError(f"the plan was decided for another run than {run.out}'s")
    if resume and overwrite:
        raise RunSetupError("resume continues the run of --out, overwrite replaces it: not both")
    check_output_folders(run)
    try:
        with OutputLock(run.out):
            if plan is None:
                plan = ResumePlan.decide(run, resume, overwrite, resume_without_buffer)
            plan.apply()
            return _train_locked(plan, progress_bar, extra_callbacks, on_eval, trust_model)
    except OutputLocked as error:
        raise RunSetupError(str(error)) from None


def _keep_objective(run: TrainingRun, model: BaseAlgorithm, resumed: bool) -> None:
    """The TD3+BC objective is code, not saved state: set it again on a resumed model, with
    the run's saved clone as reference (``bc_reference: clone``); a fresh model has it from
    :func:`build_model`, and its clone is saved here for later resumes."""
    from sb3_uav.imitation import bc_reference_of, keep_teacher_in_objective

    assert isinstance(model, TD3)  # every learner's algorithm: DDPG, MADDPG are TD3s
    assert run.imitation is not None
    if not resumed:
        clone = bc_reference_of(model)
        if clone is not None:
            state = clone.state_dict()
            write_with(run.clone_path, lambda path: th.save(state, path))
        return
    reference = None
    if run.imitation.keeps_clone:
        if not run.clone_path.exists():
            raise RunSetupError(
                f"{run.name} keeps its warm start's actor in the objective (imitation."
                f"bc_reference: clone) and {run.clone_path} is missing: a resume cannot "
                "rebuild it. Train again with --overwrite"
            )
        reference = read_clone(run.clone_path, model.policy.actor)
    keep_teacher_in_objective(model, run.config, run.imitation, reference)


def _train_locked(
    plan: ResumePlan,
    progress_bar: bool,
    extra_callbacks: list[BaseCallback] | None,
    on_eval: Callable[[int, EvaluationResult], bool] | None,
    trust_model: bool,
) -> BaseAlgorithm:
    run = plan.run
    if plan.kind == "finished":
        return plan.load_finished(trust_model)
    per_step = run.timesteps_per_env_step
    env = make_vec_env(
        run.learner,
        run.config,
        run.n_envs,
        run.seed,
        run.message_channel,
        with_state=run.with_state,
    )
    start = None
    if plan.kind == "continue":
        model, start = plan.load(env, trust_model)
    else:
        model = build_model(run, env, progress_bar)
    resumed = start is not None
    if run.imitation is not None:
        _keep_objective(run, model, resumed=resumed)
    # A resumed run keeps its id (or, recorded before ids, goes on without one).
    run_id = plan.run_id
    settings = run.to_dict()
    record = {**settings, **({RUN_ID_KEY: run_id} if run_id is not None else {})}
    write_text_atomic(run.config_path, yaml.safe_dump(record, sort_keys=False))

    # What the callbacks carry on from the run's earlier part, read before the list is built:
    # the CPU seconds up to the state resumed from, and the best evaluation, which the next
    # ones compete with.
    cpu_seconds_before = (start.cpu_seconds or 0.0) if start is not None else 0.0
    best = plan.best_so_far(trust_model) if resumed else None
    if best is not None and isinstance(on_eval, EvaluationPrinter):
        on_eval.restore_best(best.episode_return)
    # Whether a caller brings its own guard (a tune trial's).
    has_guard = any(isinstance(callback, DivergenceGuard) for callback in extra_callbacks or [])
    stop = StopOnSignal()
    callbacks: list[BaseCallback] = [
        # First: every later writer to TensorBoard writes at env steps.
        EnvStepAxis(per_step),
        stop,
        UAVMetricsCallback(per_step),
        RunConfigCallback(settings),
    ]
    # Always there: with periodic checkpoints off (checkpoint_freq 0) it only writes the
    # checkpoint of an interrupt.
    checkpointer = SafeCheckpointCallback(
        # Env steps to vector steps: each vector step advances every copy by one.
        max(run.checkpoint_freq // run.n_envs, 1) if run.checkpoint_freq else 0,
        run.checkpoint_dir,
        name_prefix=run.name,
        cpu_seconds_before=cpu_seconds_before,
        run_id=run_id,
        timesteps_per_env_step=per_step,
    )
    callbacks.append(checkpointer)
    if run.eval_freq > 0:
        callbacks.append(
            UAVEvalCallback(
                run.config,
                eval_freq=max(run.eval_freq // run.n_envs, 1),
                n_eval_episodes=run.eval_episodes,
                eval_seed=run.eval_seed,
                best_model_path=run.best_model_path,
                on_result=on_eval,
                best=best,
                run_id=run_id,
                timesteps_per_env_step=per_step,
            )
        )
    if not has_guard:
        # Every run stops at the first non-finite loss or parameter: no diverged model is saved.
        callbacks.append(DivergenceGuard())
    if progress_bar:
        callbacks.append(EnvStepProgressBar(run.env_steps, per_step))
    callbacks.extend(extra_callbacks or [])
    remaining = run.timesteps - model.num_timesteps
    if remaining > 0:
        # Said at the start: what the budget trains, and whether it trains at all.
        budget = plan_budget(run, model.num_timesteps)
        for note in (budget.rounding_note(), budget.untrained_note()):
            if note is not None:
                logger.warning(f"{run.name}: {note}")
        with _sigterm_stops(stop):
            try:
                model.learn(
                    remaining,
                    callback=CallbackList(callbacks),
                    progress_bar=False,
                    reset_num_timesteps=not resumed,
                    tb_log_name=run.name,
                    **_log_interval(model, env),
                )
            except KeyboardInterrupt as error:
                # Nothing is lost: the interrupted run resumes from this checkpoint.
                raise TrainingInterrupted(signal.SIGINT, checkpointer.save_interrupted()) from error
            if stop.signum is not None:
                raise TrainingInterrupted(stop.signum, checkpointer.save_interrupted())
    check_finite_parameters(model, run.name)
    write_with(run.model_path, model.save)
    return model


def _log_interval(model: BaseAlgorithm, env: VecEnv) -> dict[str, int]:
    """``learn``'s ``log_interval`` of an off-policy learner: one dump per joint episode. SB3
    counts each slot's episode and dumps every ``log_interval`` of them, so its default (4)
    wrote ``rollout/ep_rew_mean`` several times at one step (every slot ends together)."""
    if isinstance(model, OffPolicyAlgorithm):
        return {"log_interval": env.num_envs}
    return {}


def check_finite_parameters(model: BaseAlgorithm, name: str) -> None:
    """TrainingDiverged unless every tensor of ``model``'s policy is finite (checked before a
    model file is written).

    :param model: the trained model.
    :param name: the run's name, for the message.
    """
    broken = [
        key for key, tensor in model.policy.state_dict().items() if not th.isfinite(tensor).all()
    ]
    if broken:
        raise TrainingDiverged(
            f"{name}: {len(broken)} of {len(model.policy.state_dict())} policy tensors are not "
            f"finite (e.g. {broken[0]}): the model is not saved; lower the learning rate"
        )


def check_output_folders(run: TrainingRun) -> None:
    """RunSetupError unless the folders of ``run``'s outputs (``out``'s and TensorBoard's)
    exist or can be created, and can be written.

    :param run: the run about to be trained.
    """
    folders = [(f"out {run.out}", run.out.parent)]
    if run.tensorboard_log:
        folders.append((f"tensorboard_log {run.tensorboard_log}", Path(run.tensorboard_log)))
    for what, folder in folders:
        try:
            folder.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryFile(dir=folder):
                pass
        except OSError as error:
            raise RunSetupError(
                f"cannot write the run's outputs ({what}): {_unwritable_reason(folder, error)}"
            ) from None
    # A folder where a file goes, or a file where a folder goes, would fail late (SB3 even
    # saves NAME.zip_2 beside a folder named NAME.zip): refuse it before anything runs.
    for path in (run.model_path, run.config_path, run.best_model_path, run.best_record_path):
        if path.is_dir():
            raise RunSetupError(
                f"cannot write {path}: it is a folder; remove it or pick another --out"
            )
    if run.checkpoint_dir.exists() and not run.checkpoint_dir.is_dir():
        raise RunSetupError(
            f"cannot write checkpoints to {run.checkpoint_dir}: it is a file, not a folder; "
            "remove it or pick another --out"
        )


def _unwritable_reason(folder: Path, error: OSError) -> str:
    existing = folder
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if existing.exists() and not existing.is_dir():
        return f"folder {folder} cannot be created: {existing} is a file, not a folder"
    verb = "written" if folder.is_dir() else "created"
    return f"folder {folder} cannot be {verb}: {error.strerror or error}"


@contextmanager
def _sigterm_stops(stop: StopOnSignal) -> Iterator[None]:
    """SIGTERM asks ``stop`` to stop training while inside (main thread only, where Python
    runs signal handlers); the previous handler is restored after."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, stop.request)
    try:
        yield
    finally:
        # None: a handler not installed from Python, which cannot be put back.
        signal.signal(signal.SIGTERM, previous if previous is not None else signal.SIG_DFL)
