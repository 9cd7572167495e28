"""Training a learner end to end: env, model, callbacks, checkpoints, resume, outputs.

``train(...)`` is what ``sb3-uav train`` runs. For ``--out models/NAME`` it writes
``models/NAME.zip`` (the final model), ``models/NAME.yaml`` (the full resolved run
configuration: learner, scenario, hyperparameters, seed, budget) and
``models/NAME_checkpoints/`` (periodic model + replay-buffer + env-RNG checkpoints).
``resume=True`` continues from the newest checkpoint that loads, with its step count, replay
buffer, env RNG state and TensorBoard run, after checking the settings against ``NAME.yaml``;
an interrupt (Ctrl-C or SIGTERM) writes a checkpoint before stopping.
"""

from __future__ import annotations

import inspect
import json
import logging
import signal
import tempfile
import threading
import zipfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.save_util import json_to_data
from stable_baselines3.common.vec_env import VecEnv

from sb3_uav.callbacks import (
    CheckpointFiles,
    SafeCheckpointCallback,
    StopOnSignal,
    UAVEvalCallback,
    UAVMetricsCallback,
    check_rng_state,
    checkpoint_cpu_seconds,
    checkpoint_files,
    list_checkpoints,
    set_env_rng_state,
)
from sb3_uav.cli_args import read_yaml_mapping
from sb3_uav.envs.batch import UAVAoIBatch
from sb3_uav.envs.config import UAVAoIConfig
from sb3_uav.envs.uav_aoi.message_channel import MessageChannel
from sb3_uav.envs.validation import check_seed
from sb3_uav.evaluation import EvaluationResult, check_training_seed
from sb3_uav.learners import (
    LEARNERS,
    Learner,
    default_hyperparams,
    get_learner,
    make_model,
    merge_hyperparams,
    validate_hyperparams,
)
from sb3_uav.run_logging import RunConfigCallback
from sb3_uav.vec_env import JointView, UAVVecEnv

logger = logging.getLogger(__name__)
"""Resume decisions (checkpoints skipped, settings changed, nothing to resume) go here."""

RESUMABLE_SETTINGS = (
    "timesteps",
    "checkpoint_freq",
    "eval_freq",
    "eval_episodes",
    "eval_seed",
    "tensorboard_log",
    "device",
)
"""Settings of a run's recorded configuration that a resume may change; any other change
(learner, seed, env copies, hyperparameters, scenario) would continue another run."""


RESERVED_HYPERPARAMS = ("seed", "tensorboard_log", "device", "verbose")
"""SB3 constructor arguments a run sets itself (its own options), never hyperparameters."""


class RunSetupError(ValueError):
    """A run that cannot start as asked: its outputs cannot be written, or resuming it would
    train another run than the recorded one (the message says why and what to do)."""


class TrainingInterrupted(KeyboardInterrupt):
    """Ctrl-C or SIGTERM stopped :func:`train`, which wrote a checkpoint first.

    :param signum: the signal (``signal.SIGINT`` for Ctrl-C).
    :param checkpoint: the checkpoint written; None with checkpoints off.
    """

    def __init__(self, signum: int, checkpoint: Path | None) -> None:
        self.signum = int(signum)
        self.checkpoint = checkpoint
        where = f"checkpoint {checkpoint}" if checkpoint else "no checkpoint (checkpoints are off)"
        super().__init__(f"{signal.Signals(self.signum).name}: {where}")


@dataclass
class TrainingRun:
    """Everything that defines a training run; ``to_dict`` is the YAML written beside it.

    :param algo: learner name (see ``sb3_uav.learners.LEARNERS``).
    :param config: the scenario.
    :param timesteps: total SB3 timesteps: one per VecEnv slot per step, i.e. agent
        transitions for the per-agent views and joint transitions for the centralized one.
    :param seed: training seed, in ``[0, EVAL_SEED_OFFSET)``.
    :param n_envs: env copies (N VecEnv slots each for the per-agent views, 1 centralized).
    :param hyperparams: changes to the learner's defaults (``--hyperparams file.yaml``).
    :param out: output path without suffix (``models/NAME``).
    :param tensorboard_log: TensorBoard folder or None.
    :param checkpoint_freq: timesteps between checkpoints; ``None``: no checkpoints (an
        interrupted run then cannot resume).
    :param eval_freq: timesteps between held-out evaluations (<= 0: none).
    :param eval_episodes: held-out layouts per evaluation.
    :param eval_seed: evaluation seed of those evaluations (layouts from
        ``EVAL_SEED_OFFSET + eval_seed``); a study tunes on validation layouts (seed 1) that
        the test layouts of the results (seed 0) never share; recorded in ``NAME.yaml`` when
        not 0.
    :param device: torch device.
    :param message_channel: lost, late or noisy neighbour messages in the training env
        (``--message-loss``, ``--message-delay``, ``--message-noise``), only for a learner
        that reads the joint view (cadtc, cadtc-nosc); recorded in ``NAME.yaml`` when set.
        The held-out evaluations during training see every message.
    """

    algo: str
    config: UAVAoIConfig = field(default_factory=UAVAoIConfig)
    timesteps: int = 200_000
    seed: int = 0
    n_envs: int = 1
    hyperparams: dict[str, Any] = field(default_factory=dict)
    out: Path = Path("models/run")
    tensorboard_log: str | None = None
    checkpoint_freq: int | None = 50_000
    eval_freq: int = 25_000
    eval_episodes: int = 20
    eval_seed: int = 0
    device: str = "cpu"
    message_channel: MessageChannel | None = None

    def __post_init__(self) -> None:
        self.learner: Learner = get_learner(self.algo)
        if self.message_channel is not None and self.message_channel.is_perfect:
            self.message_channel = None
        check_message_channel(self.learner, self.message_channel)
        check_training_seed(self.seed)
        self.eval_seed = check_seed(self.eval_seed, "eval_seed") or 0
        checked = ["timesteps", "n_envs", "eval_episodes"]
        if self.checkpoint_freq is not None:
            checked.append("checkpoint_freq")
        for name in checked:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        # ``out`` is a stem: ``models/ddpg_lam0.5`` keeps its ".5"; only a ".zip" is dropped.
        self.out = Path(self.out)
        if self.out.suffix == ".zip":
            self.out = self.out.with_suffix("")
        self.resolved_hyperparams = merge_hyperparams(
            default_hyperparams(self.algo), self.hyperparams
        )
        # A typo or a bad value in --hyperparams: one message now, nothing built or written.
        validate_hyperparams(self.algo, self.resolved_hyperparams, reserved=RESERVED_HYPERPARAMS)

    @property
    def name(self) -> str:
        return self.out.name

    @property
    def model_path(self) -> Path:
        return self.out.parent / f"{self.out.name}.zip"

    @property
    def config_path(self) -> Path:
        return self.out.parent / f"{self.out.name}.yaml"

    @property
    def checkpoint_dir(self) -> Path:
        return self.out.parent / f"{self.out.name}_checkpoints"

    def to_dict(self) -> dict[str, Any]:
        return {
            "algo": self.algo,
            "seed": self.seed,
            "timesteps": self.timesteps,
            "n_envs": self.n_envs,
            "device": self.device,
            "checkpoint_freq": self.checkpoint_freq,
            "eval_freq": self.eval_freq,
            "eval_episodes": self.eval_episodes,
            "tensorboard_log": self.tensorboard_log,
            "hyperparams": self.resolved_hyperparams,
            "scenario": self.config.to_dict(),
            # Only when not the default, as runs before the setting existed recorded.
            **({"eval_seed": self.eval_seed} if self.eval_seed else {}),
            # Only when set: a run with every message has none (as runs before it).
            **(
                {"message_channel": self.message_channel.to_dict()}
                if self.message_channel is not None
                else {}
            ),
        }


def make_vec_env(
    learner: Learner,
    config: UAVAoIConfig,
    n_envs: int,
    seed: int,
    message_channel: MessageChannel | None = None,
) -> VecEnv:
    """The training VecEnv of ``learner``'s observation view (``learner.view``), with
    ``message_channel`` on the joint view's messages when given."""
    check_message_channel(learner, message_channel)
    if message_channel is None:
        return UAVVecEnv(config, n_envs, learner.view(config), seed=seed)
    return UAVVecEnv(config, n_envs, JointView(config, message_channel), seed=seed)


def check_message_channel(learner: Learner, message_channel: MessageChannel | None) -> None:
    """ValueError unless ``message_channel`` is None or ``learner`` reads the joint view, the
    one whose observations carry messages.

    :param learner: the learner trained.
    :param message_channel: the training env's message channel, if any.
    """
    if message_channel is not None and learner.view is not JointView:
        raise ValueError(
            "message_channel (--message-loss/--message-delay/--message-noise) applies to "
            f"learners that read the joint view (cadtc, cadtc-nosc); {learner.name} reads the "
            f"{learner.view.name} view and exchanges no messages"
        )


def trained_message_channel(model_path: str | Path) -> MessageChannel | None:
    """The message channel a model was trained with, from its ``NAME.yaml``; None when every
    message arrived (nothing recorded) or there is no YAML (a model saved from Python).

    :param model_path: the model file.
    """
    try:
        values = load_run_config(model_path)
    except ValueError:
        return None
    recorded = values.get("message_channel")
    return None if recorded is None else MessageChannel.from_dict(recorded)


def observation_fn_of(learner: Learner) -> Callable[[UAVAoIBatch], np.ndarray] | None:
    """The evaluation input builder of ``learner``'s observation view (``None``: the core's
    local observations)."""
    return learner.view.core_observations


def slots_per_env(learner: Learner, config: UAVAoIConfig) -> int:
    """VecEnv slots per env copy: N for the per-agent views, 1 for the centralized one.

    It is also the learner's SB3 timesteps per env step (one per slot), the one conversion of
    the env-step budgets of ``sb3-uav train``, ``tune`` and ``benchmark``.
    """
    return learner.view(config).slots_per_copy


def build_model(run: TrainingRun, env: VecEnv, progress_bar: bool = False) -> BaseAlgorithm:
    """A fresh model of ``run``'s learner with its resolved hyperparameters
    (:func:`sb3_uav.learners.make_model`, what a Python user builds too), warm-started when
    they have an ``imitation`` section (``progress_bar``: show that step's bars)."""
    model = make_model(
        run.algo,
        env,
        config=run.config,
        n_envs=run.n_envs,
        seed=run.seed,
        hyperparams=run.resolved_hyperparams,
        tensorboard_log=run.tensorboard_log,
        device=run.device,
        verbose=0,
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
) -> BaseAlgorithm:
    """Train ``run`` (resuming from its newest checkpoint if ``resume``); return the model.

    **Resume.** The run's recorded configuration (``NAME.yaml``) is the truth: a setting of
    ``run`` that differs from it raises :class:`RunSetupError` listing each difference,
    except those of :data:`RESUMABLE_SETTINGS` (logged, then recorded). The newest checkpoint
    that loads is used (newer ones that do not, e.g. truncated, are skipped with a warning
    saying why); one without its replay buffer is refused unless ``resume_without_buffer``.
    A resumed run is statistically the same as an uninterrupted one: the env's layout
    generator continues from its state saved in the checkpoint, and torch/numpy are reseeded
    from ``(seed, checkpoint steps)``, so no layout or exploration noise of the run's start
    is replayed (it is not bit-identical: an episode in progress at the checkpoint restarts
    with a fresh layout). With no checkpoint, training starts from scratch (logged); a
    finished ``NAME.zip`` is never overwritten by that: one of ``timesteps`` or more is
    returned as it is, a shorter one raises :class:`RunSetupError`.

    **Interrupts.** Ctrl-C, and SIGTERM (what schedulers send) while training in the main
    thread, write a checkpoint and raise :class:`TrainingInterrupted` (a KeyboardInterrupt).

    :param run: what to train.
    :param resume: continue from ``run.checkpoint_dir``'s newest checkpoint that loads.
    :param progress_bar: show SB3's progress bar.
    :param extra_callbacks: more callbacks (e.g. an Optuna pruning one).
    :param on_eval: the held-out evaluation's ``on_result`` hook, called with
        ``(num_timesteps, result)`` after each evaluation; returning False stops training
        (how an Optuna trial reports and gets pruned).
    :param resume_without_buffer: resume a checkpoint whose replay buffer is missing with an
        empty buffer (``--resume-without-buffer``) instead of refusing it.
    """
    check_output_folders(run)
    checkpoints = list_checkpoints(run.checkpoint_dir, run.name) if resume else []
    if resume:
        finished = _finished_timesteps(run.model_path)
        if checkpoints or finished is not None:
            check_resume_settings(run)
        if finished is not None and finished >= run.timesteps:
            logger.warning(
                f"{run.model_path} is a finished run of {finished} timesteps (timesteps "
                f"{run.timesteps} asked): nothing to resume, it is left as it is"
            )
            return run.learner.algorithm.load(run.model_path, device=run.device)
        if finished is not None and not checkpoints:
            raise RunSetupError(
                f"{run.model_path} is a finished run of {finished} timesteps and "
                f"{run.checkpoint_dir} holds no checkpoint to continue it to {run.timesteps} "
                f"from: resuming would train from scratch and overwrite it. Train to another "
                f"--out, or delete {run.model_path.name} to train this one again"
            )
        if not checkpoints:
            # An earlier start that left no checkpoint deserves a warning; a fresh run not.
            log = logger.warning if run.config_path.exists() else logger.info
            log(
                f"no checkpoint of {run.name} in {run.checkpoint_dir}: nothing to resume, "
                "training from scratch"
            )
    env = make_vec_env(run.learner, run.config, run.n_envs, run.seed, run.message_channel)
    resumed = _load_newest_checkpoint(run, env, checkpoints, resume_without_buffer)
    model = resumed if resumed is not None else build_model(run, env, progress_bar)
    imitation = run.resolved_hyperparams.get("imitation")
    if resumed is not None and imitation is not None:
        # The TD3+BC objective is code, not saved state: it is set again on a resumed model.
        from sb3_uav.imitation import ImitationSpec, keep_teacher_in_objective

        keep_teacher_in_objective(model, run.config, ImitationSpec.from_mapping(imitation))
    run.config_path.write_text(yaml.safe_dump(run.to_dict(), sort_keys=False))

    num_slots = env.num_envs
    stop = StopOnSignal()
    callbacks: list[BaseCallback] = [
        stop,
        UAVMetricsCallback(slots_per_env(run.learner, run.config)),
        RunConfigCallback(run.to_dict()),
    ]
    checkpointer = None
    if run.checkpoint_freq is not None:
        cpu_before = 0.0
        if resumed is not None:
            # The CPU seconds up to the checkpoint resumed from carry on into the next ones.
            found = checkpoint_cpu_seconds(run.checkpoint_dir, run.name, resumed.num_timesteps)
            cpu_before = found if found is not None else 0.0
        checkpointer = SafeCheckpointCallback(
            max(run.checkpoint_freq // num_slots, 1),
            run.checkpoint_dir,
            name_prefix=run.name,
            cpu_seconds_before=cpu_before,
        )
        callbacks.append(checkpointer)
    if run.eval_freq > 0:
        callbacks.append(
            UAVEvalCallback(
                run.config,
                eval_freq=max(run.eval_freq // num_slots, 1),
                n_eval_episodes=run.eval_episodes,
                eval_seed=run.eval_seed,
                observation_fn=observation_fn_of(run.learner),
                best_model_path=run.out.parent / f"{run.name}_best.zip",
                on_result=on_eval,
            )
        )
    callbacks.extend(extra_callbacks or [])
    remaining = run.timesteps - model.num_timesteps
    if remaining > 0:
        with _sigterm_stops(stop):
            try:
                model.learn(
                    remaining,
                    callback=CallbackList(callbacks),
                    progress_bar=progress_bar,
                    reset_num_timesteps=resumed is None,
                    tb_log_name=run.name,
                )
            except KeyboardInterrupt as error:
                # Nothing is lost: the interrupted run resumes from this checkpoint.
                saved = checkpointer.save_interrupted() if checkpointer is not None else None
                raise TrainingInterrupted(signal.SIGINT, saved) from error
            if stop.signum is not None:
                saved = checkpointer.save_interrupted() if checkpointer is not None else None
                raise TrainingInterrupted(stop.signum, saved)
    model.save(run.model_path)
    return model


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


def _unwritable_reason(folder: Path, error: OSError) -> str:
    existing = folder
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if existing.exists() and not existing.is_dir():
        return f"folder {folder} cannot be created: {existing} is a file, not a folder"
    verb = "written" if folder.is_dir() else "created"
    return f"folder {folder} cannot be {verb}: {error.strerror or error}"


def check_resume_settings(run: TrainingRun) -> None:
    """Compare ``run`` with its recorded configuration (``NAME.yaml``) before resuming it.

    RunSetupError listing each differing setting (recorded vs given) unless all are in
    :data:`RESUMABLE_SETTINGS`, which are logged; a warning if nothing was recorded.

    :param run: the run about to be resumed.
    """
    if not run.config_path.exists():
        logger.warning(
            f"{run.config_path} is missing: the settings given cannot be checked against "
            "those the checkpoints were trained with"
        )
        return
    try:
        recorded = read_yaml_mapping(
            run.config_path, "the recorded configuration of the run to resume"
        )
    except ValueError as error:
        raise RunSetupError(str(error)) from None
    if "algo" not in recorded:
        raise RunSetupError(f"{run.config_path} is not an sb3-uav run configuration")
    refused, accepted = resume_differences(recorded, run.to_dict())
    if refused:
        allowed = ", ".join(_flag(name) for name in RESUMABLE_SETTINGS)
        raise RunSetupError(
            f"cannot resume {run.out}: the recorded configuration {run.config_path} is what "
            "its checkpoints were trained with, and these settings differ (recorded vs "
            "given):\n" + "\n".join(refused) + "\nResume with the recorded settings or train "
            f"to another --out; only {allowed} may change on resume"
        )
    if accepted:
        logger.warning(
            f"resuming {run.out} with changed settings (safe on resume, recorded in "
            f"{run.config_path.name}):\n" + "\n".join(accepted)
        )


_ABSENT = object()


def resume_differences(
    recorded: dict[str, Any], given: dict[str, Any]
) -> tuple[list[str], list[str]]:
    """The settings of ``given`` that differ from ``recorded`` (both ``TrainingRun.to_dict()``
    forms), as lines ``"  name: recorded X, given Y"``: ``(refused, accepted on resume)``.

    Nested settings are named by their path (``scenario.num_uavs``,
    ``hyperparams.policy_kwargs.net_arch``); a recorded scenario gets the defaults of the
    fields it lacks first.

    :param recorded: the configuration read from ``NAME.yaml``.
    :param given: the configuration of the run about to resume.
    """
    # What the YAML round trip makes of it (tuples become lists...), as it was recorded.
    given = yaml.safe_load(yaml.safe_dump(given, sort_keys=False))
    recorded = dict(recorded)
    if isinstance(recorded.get("scenario"), dict):
        try:
            recorded["scenario"] = UAVAoIConfig.from_dict(recorded["scenario"]).to_dict()
        except (TypeError, ValueError):
            pass  # compared as it is: its differences are listed
    flat_recorded, flat_given = _flatten(recorded), _flatten(given)
    refused, accepted = [], []
    for name in sorted(flat_recorded.keys() | flat_given.keys()):
        old, new = flat_recorded.get(name, _ABSENT), flat_given.get(name, _ABSENT)
        if old == new:
            continue
        line = f"  {name}: recorded {_shown(old)}, given {_shown(new)}"
        (accepted if name in RESUMABLE_SETTINGS else refused).append(line)
    return refused, accepted


def _flatten(values: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    flat: dict[str, Any] = {}
    for key, value in values.items():
        if isinstance(value, dict):
            flat.update(_flatten(value, f"{prefix}{key}."))
        else:
            flat[f"{prefix}{key}"] = value
    return flat


def _shown(value: Any) -> str:
    if value is _ABSENT:
        return "(not set)"
    return json.dumps(value, default=str)


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def _first_line(error: BaseException) -> str:
    text = str(error).strip()
    line = text.splitlines()[0] if text else ""
    if len(line) > 200:
        line = line[:197] + "..."
    return f"{type(error).__name__}: {line}" if line else type(error).__name__


def _finished_timesteps(model_path: Path) -> int | None:
    """The step count of a finished model zip (read from its ``data``), None if there is none
    or it does not read as one (a warning: resuming then replaces it)."""
    if not model_path.exists():
        return None
    try:
        with zipfile.ZipFile(model_path) as archive:
            data = json.loads(archive.read("data"))
        return int(data["num_timesteps"])
    except (OSError, zipfile.BadZipFile, KeyError, TypeError, ValueError) as error:
        logger.warning(
            f"{model_path} does not read as a model ({_first_line(error)}): resuming replaces it"
        )
        return None


class _Unloadable(Exception):
    """A checkpoint file that does not load (the message says which and why)."""


def _load_newest_checkpoint(
    run: TrainingRun,
    env: VecEnv,
    checkpoints: list[tuple[int, Path]],
    resume_without_buffer: bool,
) -> BaseAlgorithm | None:
    """The model of the newest of ``checkpoints`` that loads, with its replay buffer and env
    RNG state restored, or None if there are none; RunSetupError if none loads."""
    if not checkpoints:
        return None
    skipped = []
    for steps, _ in reversed(checkpoints):
        files = checkpoint_files(run.checkpoint_dir, run.name, steps)
        try:
            model = _load_checkpoint(run, env, files, steps, resume_without_buffer)
        except _Unloadable as error:
            skipped.append(f"  {files.model.name}: {error}")
            logger.warning(f"skipping checkpoint {files.model}: {error}; trying an older one")
            continue
        if skipped:
            logger.warning(
                f"resuming from {files.model} ({steps} timesteps), the newest checkpoint "
                f"that loads ({len(skipped)} newer skipped)"
            )
        else:
            logger.info(f"resuming from {files.model} ({steps} timesteps)")
        return model
    raise RunSetupError(
        f"no checkpoint in {run.checkpoint_dir} loads:\n" + "\n".join(skipped) + "\nDelete "
        "them to train from scratch, or train to another --out"
    )


def _load_checkpoint(
    run: TrainingRun,
    env: VecEnv,
    files: CheckpointFiles,
    steps: int,
    resume_without_buffer: bool,
) -> BaseAlgorithm:
    # Any failure to read a file (truncated, empty, not a zip, not a pickle) means this
    # checkpoint does not load; the reason goes into the warning.
    try:
        model = run.learner.algorithm.load(
            files.model, env=env, device=run.device, tensorboard_log=run.tensorboard_log
        )
    except Exception as error:
        raise _Unloadable(f"the model does not load ({_first_line(error)})") from error
    if getattr(model, "replay_buffer", None) is not None:
        if files.replay_buffer.exists():
            try:
                model.load_replay_buffer(files.replay_buffer)
            except Exception as error:
                raise _Unloadable(
                    f"its replay buffer {files.replay_buffer.name} does not load "
                    f"({_first_line(error)})"
                ) from error
        elif resume_without_buffer:
            logger.warning(
                f"checkpoint {files.model} has no replay buffer: resuming with an empty one, "
                "as asked"
            )
        else:
            older = [
                path.name
                for old_steps, path in list_checkpoints(run.checkpoint_dir, run.name)
                if old_steps < steps
                and checkpoint_files(run.checkpoint_dir, run.name, old_steps).replay_buffer.exists()
            ]
            hint = f", or delete it to resume from {older[-1]}" if older else ""
            raise RunSetupError(
                f"checkpoint {files.model} has no replay buffer ({files.replay_buffer.name} is "
                "missing): resuming it would start from an empty buffer and train another run "
                f"than the interrupted one. Pass --resume-without-buffer (resume_without_buffer"
                f"=True) to resume it with an empty buffer anyway{hint}"
            )
    env_rng = None
    if files.env_rng.exists():
        try:
            env_rng = json.loads(files.env_rng.read_text(encoding="utf-8"))
            check_rng_state(env_rng)
        except (OSError, ValueError) as error:
            raise _Unloadable(
                f"its env RNG state {files.env_rng.name} does not load ({_first_line(error)})"
            ) from error
    else:
        logger.warning(
            f"checkpoint {files.model} has no env RNG state (written by an older sb3-uav): "
            "the env's layouts are drawn from a seed derived from the run seed and the "
            "checkpoint's steps"
        )
    # Loading reseeded torch, numpy and the env with the run seed: reseed from (seed, steps)
    # so the resumed part replays neither the start's exploration noise nor its layouts.
    model.set_random_seed(resume_seed(run.seed, steps))
    if env_rng is not None:
        # The env's seed applies at its next reset: spend it here, then continue the saved
        # generator, which SB3's first reset in learn() draws from.
        env.reset()
        set_env_rng_state(env, env_rng)
    return model


def resume_seed(seed: int, steps: int) -> int:
    """The seed of torch, numpy and the env when run ``seed`` resumes at ``steps`` timesteps:
    another one per checkpoint, the same on every resume of that checkpoint."""
    return int(np.random.SeedSequence([seed, steps]).generate_state(1)[0])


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


def load_run_config(model_path: str | Path) -> dict[str, Any]:
    """The resolved run configuration written beside a trained model (``NAME.yaml``)."""
    model_path = Path(model_path)
    stem = model_path.name.removesuffix(".zip")
    config_path = model_path.parent / f"{stem}.yaml"
    if not config_path.exists():
        zip_path = model_path.parent / f"{stem}.zip"
        if not model_path.exists() and not zip_path.exists():
            # The model is what was asked for: say that it is missing, not its YAML.
            raise FileNotFoundError(f"{zip_path} not found: there is no model file there")
        raise ValueError(
            f"{config_path} not found: sb3-uav writes it beside every model it trains; it "
            "tells which learner and scenario the model belongs to"
        )
    return _read_run_config(config_path)


def _read_run_config(config_path: Path) -> dict[str, Any]:
    """The run configuration in ``config_path``, checked: ValueError saying what is wrong."""
    values = read_yaml_mapping(config_path, "the run configuration beside the model")
    where = f"{config_path} (the run configuration beside the model)"
    if "algo" not in values or "scenario" not in values:
        raise ValueError(f"{where} is not an sb3-uav run configuration (no algo and scenario)")
    if values["algo"] not in LEARNERS:
        raise ValueError(f"{where} names the learner {values['algo']!r}; known: {sorted(LEARNERS)}")
    if not isinstance(values["scenario"], dict):
        raise ValueError(f"{where}: scenario must be a mapping of UAVAoIConfig fields")
    try:
        UAVAoIConfig.from_dict(values["scenario"])
    except (TypeError, ValueError) as error:
        raise ValueError(f"{where}: scenario: {error}") from None
    return values


def zip_learner(model_path: str | Path) -> Learner:
    """The learner whose model a saved SB3 zip holds, read from the zip itself.

    SB3 stores the policy class (not the algorithm) in the zip's ``data`` JSON: it names the
    learner, and for a policy two learners share (``TD3Policy``: ddpg / td3; ``MADDPGPolicy``:
    maddpg / matd3) the TD3 settings stored beside it (``policy_delay``, target policy
    smoothing) tell them apart. ValueError if the zip holds no sb3-uav learner's model.

    :param model_path: the model file (``.zip`` may be left out).
    """
    path = _zip_path(model_path)
    try:
        with zipfile.ZipFile(path) as archive:
            data = json.loads(archive.read("data"))
        stored = json.dumps({"policy_class": data["policy_class"]})
        policy_class = json_to_data(stored).get("policy_class")
    except (zipfile.BadZipFile, KeyError, json.JSONDecodeError) as error:
        raise ValueError(f"{path} is not a Stable-Baselines3 model file ({error})") from None
    if not isinstance(policy_class, type):
        raise ValueError(f"{path}: its policy class could not be read (is its package installed?)")
    candidates = [
        learner for learner in LEARNERS.values() if _policy_class(learner) is policy_class
    ]
    if not candidates:
        raise ValueError(
            f"{path} holds a {policy_class.__name__} model, which no sb3-uav learner trains "
            f"({', '.join(sorted(LEARNERS))})"
        )
    smoothed = int(data.get("policy_delay", 1)) > 1 or (
        float(data.get("target_policy_noise", 0.0)) > 0
        and float(data.get("target_noise_clip", 0.0)) > 0
    )
    same = [learner for learner in candidates if _smooths(learner.algorithm) == smoothed]
    return (same or candidates)[0]


def _zip_path(model_path: str | Path) -> Path:
    path = Path(model_path)
    if not path.exists() and path.suffix != ".zip" and path.with_name(f"{path.name}.zip").exists():
        return path.with_name(f"{path.name}.zip")
    if not path.exists():
        raise FileNotFoundError(f"{path} not found: there is no model file there")
    return path


def _policy_class(learner: Learner) -> type:
    """The policy class of ``learner`` (an SB3 alias such as ``"MlpPolicy"`` resolved)."""
    if isinstance(learner.policy, str):
        return learner.algorithm.policy_aliases[learner.policy]
    return learner.policy


def _smooths(algorithm: type[BaseAlgorithm]) -> bool:
    """Whether ``algorithm``'s defaults are TD3's (delayed updates or target smoothing)."""
    parameters = inspect.signature(algorithm.__init__).parameters

    def default(name: str, value: float) -> float:
        parameter = parameters.get(name)
        return value if parameter is None else parameter.default

    return default("policy_delay", 1) > 1 or (
        default("target_policy_noise", 0.0) > 0 and default("target_noise_clip", 0.0) > 0
    )


def load_model(
    model_path: str | Path, device: str = "cpu"
) -> tuple[BaseAlgorithm, Learner, UAVAoIConfig | None]:
    """Load a trained model with its learner and training scenario.

    For a model ``sb3-uav train`` wrote, both come from the run configuration beside it
    (``NAME.yaml``), which is checked against the zip: ValueError when the YAML is invalid or
    its learner is not the one the zip holds (:func:`zip_learner`), e.g. a DDPG model
    labelled maddpg. For a model saved from plain Python (``model.save``, no YAML) the
    learner comes from the zip and the scenario is ``None`` (unknown).

    :param model_path: the model file.
    :param device: torch device.
    """
    path = _zip_path(model_path)
    held = zip_learner(path)
    config_path = path.parent / f"{path.name.removesuffix('.zip')}.yaml"
    config = None
    learner = held
    if config_path.exists():
        values = load_run_config(path)
        learner = get_learner(values["algo"])
        if _policy_class(learner) is not _policy_class(held):
            raise ValueError(
                f"{config_path} labels the model {learner.name} ({learner.algorithm.__name__} "
                f"with {_policy_class(learner).__name__}) but {path} holds a "
                f"{_policy_class(held).__name__} model ({held.name}): the two files do not "
                "belong together"
            )
        config = UAVAoIConfig.from_dict(values["scenario"])
    model = learner.algorithm.load(path, device=device)
    return model, learner, config
