"""Resume decided in one place: what the files of a run hold, read once, and what a run does
with them, with the reason.

:class:`RunState` reads the files of one ``--out`` once: the run record (``NAME.yaml``), the
final model's step count (``NAME.zip``), the best model's record (``NAME_best.json``) and
each checkpoint's manifest. :meth:`ResumePlan.decide` turns it and the run asked for into one
of three plans:

- ``fresh``: train from scratch: a new run, one that ``--overwrite`` replaces (its outputs
  are removed first), or a resume with nothing to continue;
- ``continue``: load a saved state and train on from its step count: the run's newest
  checkpoint, or its final model when that is newer and the learner is on-policy (a PPO
  model is its whole state; an off-policy one also needs its replay buffer, which only the
  checkpoints hold), with the older checkpoints to fall back on when it does not load and
  the best held-out score so far;
- ``finished``: the final model already has the budget: it is returned as it is.

:func:`sb3_uav.training.trainer.train` carries a plan out (deciding it itself when given
none); ``sb3-uav train``, the benchmark runner and the tune objective decide theirs here.
"""

from __future__ import annotations

import json
import logging
import secrets
import shutil
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.vec_env import VecEnv

from sb3_uav.evaluation import evaluate_on_heldout
from sb3_uav.files import read_yaml_mapping
from sb3_uav.learners.model_files import UntrustedModelError, load_sb3_model
from sb3_uav.learners.model_zip import first_line
from sb3_uav.training.callbacks import BestModelRecord
from sb3_uav.training.checkpoints import (
    RUN_ID_KEY,
    SavedCheckpoint,
    UnloadableCheckpoint,
    check_buffer_hash,
    list_checkpoints,
    read_env_rng,
    resume_seed,
    resume_settings_note,
    set_env_rng_state,
)
from sb3_uav.training.run import RunFiles, RunSetupError, TrainingRun

logger = logging.getLogger(__name__)
"""What a resume decides and loads (checkpoints skipped, settings changed, the best so far)."""

PlanKind = Literal["fresh", "continue", "finished"]


@dataclass(frozen=True)
class RunState:
    """What the files of one ``--out`` hold, read once (nothing is loaded or unpickled).

    :param files: the run's file names.
    :param record: the run record (``NAME.yaml``) as a mapping; None when it is missing or
        does not read (``record_error`` says why).
    :param record_error: why the record that is there does not read.
    :param final_timesteps: the final model's step count (SB3 timesteps, from its data); None
        when there is none or it does not read (``final_error`` says why).
    :param final_error: why the final model that is there does not read.
    :param best_record: the best model's record (``NAME_best.json``), None if none reads.
    :param has_best_model: whether ``NAME_best.zip`` is there.
    :param checkpoints: the complete checkpoints, oldest first.
    :param outputs: the run's outputs that exist (model, record, best model and record,
        checkpoint folder, warm-start clone): what ``--overwrite`` removes.
    """

    files: RunFiles
    record: dict[str, Any] | None
    record_error: str | None
    final_timesteps: int | None
    final_error: str | None
    best_record: BestModelRecord | None
    has_best_model: bool
    checkpoints: tuple[SavedCheckpoint, ...]
    outputs: tuple[Path, ...]

    @classmethod
    def read(cls, out: str | Path | RunFiles) -> RunState:
        """Read the files of the run that trains to ``out`` (``models/NAME``, or its files)."""
        files = out if isinstance(out, RunFiles) else RunFiles(Path(out))
        record, record_error = None, None
        if files.config_path.exists():
            try:
                record = read_yaml_mapping(files.config_path, "the run record")
            except ValueError as error:
                record_error = str(error)
        final, final_error = _final_timesteps(files.model_path)
        folder = files.checkpoint_dir
        checkpoints = tuple(
            [
                SavedCheckpoint.read(folder, files.name, env_steps)
                for env_steps, _ in list_checkpoints(folder, files.name, 1)
            ]
        )
        candidates = (
            files.model_path,
            files.config_path,
            files.best_model_path,
            files.best_record_path,
            files.checkpoint_dir,
            files.clone_path,
        )
        return cls(
            files=files,
            record=record,
            record_error=record_error,
            final_timesteps=final,
            final_error=final_error,
            best_record=BestModelRecord.read(files.best_record_path),
            has_best_model=files.best_model_path.exists(),
            checkpoints=checkpoints,
            outputs=tuple(path for path in candidates if path.exists()),
        )

    @property
    def run_id(self) -> str | None:
        """The run id the record holds (None: no record, or one written before run ids)."""
        value = (self.record or {}).get(RUN_ID_KEY)
        return value if isinstance(value, str) else None

    def holds_a_run(self) -> bool:
        """Whether any of a run is here: its record, its model or a checkpoint."""
        return (
            self.record is not None
            or self.record_error is not None
            or self.final_timesteps is not None
            or self.final_error is not None
            or bool(self.checkpoints)
        )


def new_run_id() -> str:
    """A fresh run id, 12 hex digits: the plan of a fresh run gives it one (recorded in
    ``NAME.yaml`` and in each of its checkpoints)."""
    return secrets.token_hex(6)


def _final_timesteps(model_path: Path) -> tuple[int | None, str | None]:
    """The step count of a final model zip (from its ``data``) or why it does not read."""
    if not model_path.exists():
        return None, None
    try:
        with zipfile.ZipFile(model_path) as archive:
            data = json.loads(archive.read("data"))
        return int(data["num_timesteps"]), None
    except (OSError, zipfile.BadZipFile, KeyError, TypeError, ValueError) as error:
        return None, f"{model_path} does not read as a model ({first_line(error)})"


@dataclass(frozen=True)
class ResumePoint:
    """A saved state a run continues from: one of its checkpoints, or its final model.

    :param model: the model zip.
    :param timesteps: its step count (SB3 timesteps).
    :param checkpoint: the checkpoint; None for the final model (``NAME.zip``), which holds
        no replay buffer, no env RNG state and no CPU seconds.
    """

    model: Path
    timesteps: int
    checkpoint: SavedCheckpoint | None = None

    @property
    def cpu_seconds(self) -> float | None:
        """The run's CPU seconds up to this state (None: not recorded)."""
        return None if self.checkpoint is None else self.checkpoint.cpu_seconds


@dataclass(frozen=True)
class ResumePlan:
    """What a run does at its start, decided once (:meth:`decide`), with the reason.

    :param run: the run it was decided for.
    :param kind: ``"fresh"``, ``"continue"`` or ``"finished"``.
    :param reason: why, in one line (a ``continue`` plan says it once its start loads).
    :param run_id: the run id it trains under: a new one for a fresh run, else the record's
        (None for a record written before run ids).
    :param reason_level: the logging level ``reason`` is said at (a warning where steps are
        trained again).
    :param start: ``continue``: the state loaded first; ``finished``: the final model.
    :param fallbacks: ``continue``: the run's older checkpoints, newest first, tried in turn
        when ``start`` does not load.
    :param skipped: lines naming the checkpoints that are not this run's, and why.
    :param best: the best model's record, which the next evaluations compete with.
    :param rescore_best: why ``NAME_best.zip`` is scored again before it competes (no record
        of its score, or one on other evaluations); None: ``best`` is taken as it is.
    :param remove: ``fresh`` with ``--overwrite``: the earlier run's outputs, removed first.
    :param notes: ``(logging level, line)`` said when the plan is carried out.
    :param resume_without_buffer: a checkpoint without its replay buffer continues with an
        empty one instead of being refused.
    """

    run: TrainingRun
    kind: PlanKind
    reason: str
    run_id: str | None
    reason_level: int = logging.INFO
    start: ResumePoint | None = None
    fallbacks: tuple[ResumePoint, ...] = ()
    skipped: tuple[str, ...] = ()
    best: BestModelRecord | None = None
    rescore_best: str | None = None
    remove: tuple[Path, ...] = ()
    notes: tuple[tuple[int, str], ...] = ()
    resume_without_buffer: bool = False

    @classmethod
    def decide(
        cls,
        run: TrainingRun,
        resume: bool = False,
        overwrite: bool = False,
        resume_without_buffer: bool = False,
        state: RunState | None = None,
    ) -> ResumePlan:
        """The plan of ``run``: RunSetupError (one message saying what to do) for a run that
        cannot start as asked, before anything is written.

        Without ``resume`` the run is fresh: an ``out`` that holds another run is refused
        unless ``overwrite``, which removes its outputs first. With ``resume`` the record is
        the truth (:func:`~sb3_uav.training.checkpoints.resume_settings_note`), and:

        - a final model of the budget or more: ``finished``;
        - a final model newer than every checkpoint of the run: ``continue`` from it for an
          on-policy learner; an off-policy one continues from its newest checkpoint (saying
          so: the steps between are trained again), or is refused without one;
        - else its newest checkpoint: ``continue`` (a checkpoint that records another run id
          is an earlier run's, left in the folder, and skipped);
        - nothing: ``fresh`` (said; a warning when an earlier start left its record).

        :param run: the run asked for.
        :param resume: continue the run ``run.out`` holds.
        :param overwrite: a fresh run replaces the run ``run.out`` holds.
        :param resume_without_buffer: see :attr:`resume_without_buffer`.
        :param state: the files of ``run.out`` already read (``sb3-uav train`` read them to
            build the run); None reads them now.
        """
        if resume and overwrite:
            raise RunSetupError(
                "resume continues the run of --out, overwrite replaces it: not both"
            )
        if state is None:
            state = RunState.read(run.files)
        elif state.files != run.files:
            raise ValueError(f"the files read are those of {state.files.out}, not of {run.out}")
        if not resume:
            return cls._fresh(run, state, overwrite)
        return cls._resume(run, state, resume_without_buffer)

    @classmethod
    def _fresh(cls, run: TrainingRun, state: RunState, overwrite: bool) -> ResumePlan:
        if not state.outputs:
            return cls(run, "fresh", "a new run", new_run_id())
        if not overwrite:
            names = ", ".join(path.name for path in state.outputs)
            raise RunSetupError(
                f"{run.out} already holds a run ({names}): --resume continues it, --overwrite "
                "replaces it (its files are removed first), or train to another --out"
            )
        line = f"--overwrite: removed the earlier run of {run.out} ({len(state.outputs)} outputs)"
        return cls(
            run,
            "fresh",
            f"--overwrite replaces the earlier run of {run.out}",
            new_run_id(),
            remove=state.outputs,
            notes=((logging.WARNING, line),),
        )

    @classmethod
    def _resume(cls, run: TrainingRun, state: RunState, without_buffer: bool) -> ResumePlan:
        files, per_step = state.files, run.timesteps_per_env_step
        notes: list[tuple[int, str]] = []
        if state.final_error is not None:
            notes.append((logging.WARNING, f"{state.final_error}: resuming replaces it"))
        final = state.final_timesteps
        if state.checkpoints or final is not None:
            if state.record_error is not None:
                raise RunSetupError(state.record_error)
            note = resume_settings_note(run, state.record)
            if note is not None:
                notes.append((logging.WARNING, note))
        if final is not None and final >= run.timesteps:
            reason = (
                f"{files.model_path} is a finished run of {final // per_step} env steps "
                f"({run.env_steps} asked): nothing to resume, it is left as it is"
            )
            notes.append((logging.WARNING, reason))
            return cls(
                run,
                "finished",
                reason,
                state.run_id,
                start=ResumePoint(files.model_path, final),
                notes=tuple(notes),
            )
        run_id = state.run_id
        own: list[ResumePoint] = []
        skipped: list[str] = []
        for checkpoint in reversed(state.checkpoints):
            if checkpoint.run_id == run_id:
                timesteps = checkpoint.env_steps * per_step
                own.append(ResumePoint(checkpoint.files.model, timesteps, checkpoint))
                continue
            why = (
                f"it belongs to run {checkpoint.run_id or '(none recorded)'}, not to this run "
                f"({run_id or 'none recorded'})"
            )
            skipped.append(f"  {checkpoint.files.model.name}: {why}")
            notes.append((logging.WARNING, f"skipping checkpoint {checkpoint.files.model}: {why}"))
        if not own and final is None:
            if skipped:
                raise RunSetupError(
                    f"no checkpoint in {files.checkpoint_dir} loads:\n"
                    + "\n".join(skipped)
                    + "\nDelete them to train from scratch, or train to another --out"
                )
            reason = (
                f"no checkpoint of {run.name} in {files.checkpoint_dir}: nothing to resume, "
                "training from scratch"
            )
            # An earlier start that left no checkpoint deserves a warning; a fresh run not.
            earlier = state.record is not None or state.record_error is not None
            notes.append((logging.WARNING if earlier else logging.INFO, reason))
            return cls(run, "fresh", reason, new_run_id(), notes=tuple(notes))
        newest = own[0] if own else None
        level = logging.INFO
        if final is None or (newest is not None and final <= newest.timesteps):
            assert newest is not None  # no checkpoint and no final model started afresh
            start, fallbacks = newest, own[1:]
            reason = f"resuming from {newest.model} ({newest.timesteps // per_step} env steps)"
        elif not issubclass(run.learner.algorithm, OffPolicyAlgorithm):
            start, fallbacks = ResumePoint(files.model_path, final), own
            reason = (
                f"continuing from {files.model_path.name} ({final // per_step} env steps), "
                "newer than every checkpoint of the run: an on-policy learner's model is its "
                "whole state"
            )
        elif newest is None:
            raise RunSetupError(
                f"{files.model_path} is a finished run of {final // per_step} env steps and "
                f"{files.checkpoint_dir} holds no checkpoint to continue it to "
                f"{run.env_steps} env steps from: resuming would train from scratch and "
                f"overwrite it. Train to another --out, or delete {files.model_path.name} to "
                "train this one again"
            )
        else:
            start, fallbacks, level = newest, own[1:], logging.WARNING
            reason = (
                f"resuming from checkpoint {newest.model.name} ({newest.timesteps // per_step} "
                f"env steps), not from {files.model_path.name} ({final // per_step} env "
                "steps): an off-policy run goes on with its replay buffer, which only its "
                f"checkpoints hold, so the {(final - newest.timesteps) // per_step} env steps "
                "between are trained again"
            )
        return cls._continuing(
            run, state, start, fallbacks, skipped, notes, (reason, level), without_buffer
        )

    @classmethod
    def _continuing(
        cls,
        run: TrainingRun,
        state: RunState,
        start: ResumePoint,
        fallbacks: list[ResumePoint],
        skipped: list[str],
        notes: list[tuple[int, str]],
        reason: tuple[str, int],
        without_buffer: bool,
    ) -> ResumePlan:
        """A ``continue`` plan from ``start`` (``reason``: the line saying so and its logging
        level), with the best so far that its evaluations compete with."""
        run_id = state.run_id
        best, rescore = None, None
        files = state.files
        record = state.best_record
        if run.eval_freq > 0 and state.has_best_model:
            if record is not None and record.run_id != run_id:
                notes.append(
                    (
                        logging.WARNING,
                        f"{files.best_record_path.name} belongs to run {record.run_id}, not to "
                        f"this run ({run_id}): {files.best_model_path.name} is replaced at the "
                        "next evaluation",
                    )
                )
            elif record is not None and (record.eval_seed, record.eval_episodes) == (
                run.eval_seed,
                run.eval_episodes,
            ):
                best = record
                notes.append(
                    (
                        logging.INFO,
                        f"best so far: {files.best_model_path.name}, held-out return "
                        f"{record.episode_return:.6g} at {record.env_steps:,} env steps",
                    )
                )
            elif record is None:
                rescore = "has no record of its score (an older sb3-uav)"
            else:
                rescore = (
                    f"was scored on evaluation seed {record.eval_seed} over "
                    f"{record.eval_episodes} layouts"
                )
        return cls(
            run,
            "continue",
            reason[0],
            run_id,
            start=start,
            reason_level=reason[1],
            fallbacks=tuple(fallbacks),
            skipped=tuple(skipped),
            best=best,
            rescore_best=rescore,
            notes=tuple(notes),
            resume_without_buffer=without_buffer,
        )

    def apply(self) -> None:
        """Carry the plan out before training: remove the outputs it replaces (``remove``,
        what ``--overwrite`` clears) and log its notes (what it decided and why, where a reader
        should know)."""
        for path in self.remove:
            if path.is_dir():
                shutil.rmtree(path)
            else:
                path.unlink(missing_ok=True)
        for level, line in self.notes:
            logger.log(level, line)

    def load_finished(self, trust_model: bool = False) -> BaseAlgorithm:
        """The final model of a ``finished`` plan, loaded as data
        (:func:`~sb3_uav.learners.model_files.load_sb3_model`; ``trust_model`` unpickles it).
        """
        assert self.kind == "finished" and self.start is not None
        run = self.run
        try:
            return load_sb3_model(
                self.start.model, run.learner, run.to_dict(), trust_model, device=run.device
            )
        except ValueError as error:
            raise RunSetupError(str(error)) from None

    def load(self, env: VecEnv, trust_model: bool = False) -> tuple[BaseAlgorithm, ResumePoint]:
        """The model of a ``continue`` plan: ``start``, or the newest of ``fallbacks`` that
        loads, with its replay buffer and env RNG state restored; and the state it is.

        RunSetupError if none loads (listing each and why), or if one holds a pickled object
        the run's record does not rebuild (``trust_model`` unpickles it, running code from
        the file). A resumed run is reseeded from ``(seed, steps)``: it replays neither the
        exploration noise nor the layouts of the run's start.

        :param env: the run's training VecEnv.
        :param trust_model: load the zips the SB3 way (``--trust-model``).
        """
        assert self.kind == "continue" and self.start is not None
        per_step = self.run.timesteps_per_env_step
        skipped = list(self.skipped)
        for point in (self.start, *self.fallbacks):
            what = "checkpoint" if point.checkpoint is not None else "the final model"
            try:
                model = self._load_point(env, point, trust_model)
            except UnloadableCheckpoint as error:
                skipped.append(f"  {point.model.name}: {error}")
                logger.warning(f"skipping {what} {point.model}: {error}; trying an older one")
                continue
            if skipped:
                logger.warning(
                    f"resuming from {point.model} ({point.timesteps // per_step} env steps), the "
                    f"newest checkpoint that loads ({len(skipped)} newer skipped)"
                )
            else:
                # The start loaded: where from, and why there.
                logger.log(self.reason_level, self.reason)
            return model, point
        raise RunSetupError(
            f"no checkpoint in {self.run.checkpoint_dir} loads:\n" + "\n".join(skipped) + "\n"
            "Delete them to train from scratch, or train to another --out"
        )

    def _load_point(self, env: VecEnv, point: ResumePoint, trust_model: bool) -> BaseAlgorithm:
        run = self.run
        # Any failure to read a file (truncated, empty, not a zip, not a pickle) means this
        # state does not load; the reason goes into the warning. A zip that would run code
        # is no damaged file: refused, older ones of the same run being written the same way.
        try:
            model = load_sb3_model(
                point.model,
                run.learner,
                run.to_dict(),
                trust_model,
                env=env,
                device=run.device,
                tensorboard_log=run.tensorboard_log,
            )
        except UntrustedModelError as error:
            raise RunSetupError(str(error)) from None
        except Exception as error:
            raise UnloadableCheckpoint(f"the model does not load ({first_line(error)})") from error
        checkpoint = point.checkpoint
        env_rng = None
        if checkpoint is not None:
            if isinstance(model, OffPolicyAlgorithm) and model.replay_buffer is not None:
                self._load_buffer(model, checkpoint)
            env_rng = read_env_rng(checkpoint.files)
        # Loading reseeded torch, numpy and the env with the run seed: reseed from (seed,
        # steps) so the resumed part replays neither the start's exploration noise nor its
        # layouts (drawn from this seed where no env RNG state was saved: the final model).
        model.set_random_seed(resume_seed(run.seed, point.timesteps))
        if env_rng is not None:
            # The env's seed applies at its next reset: spend it here, then continue the saved
            # generator, which SB3's first reset in learn() draws from.
            env.reset()
            set_env_rng_state(env, env_rng)
        return model

    def _load_buffer(self, model: OffPolicyAlgorithm, checkpoint: SavedCheckpoint) -> None:
        files = checkpoint.files
        if checkpoint.has_buffer:
            check_buffer_hash(checkpoint)
            try:
                model.load_replay_buffer(files.replay_buffer)
            except Exception as error:
                raise UnloadableCheckpoint(
                    f"its replay buffer {files.replay_buffer.name} does not load "
                    f"({first_line(error)})"
                ) from error
        elif self.resume_without_buffer:
            logger.warning(
                f"checkpoint {files.model} has no replay buffer: resuming with an empty one, "
                "as asked"
            )
        else:
            older = [
                point.model.name
                for point in self.fallbacks
                if point.checkpoint is not None
                and point.checkpoint.env_steps < checkpoint.env_steps
                and point.checkpoint.has_buffer
            ]
            hint = f", or delete it to resume from {older[0]}" if older else ""
            raise RunSetupError(
                f"checkpoint {files.model} has no replay buffer ({files.replay_buffer.name} is "
                "missing): resuming it would start from an empty buffer and train another run "
                f"than the interrupted one. Pass --resume-without-buffer (resume_without_buffer"
                f"=True) to resume it with an empty buffer anyway{hint}"
            )

    def best_so_far(self, trust_model: bool = False) -> BestModelRecord | None:
        """The best model's record that a ``continue`` plan's evaluations compete with: the
        recorded one, or, for a best model without a record of the run's evaluations (an
        older sb3-uav, or a resume that changed ``eval_seed`` or ``eval_episodes``), its
        score on them, computed now and recorded; None: no best model of this run.

        :param trust_model: load a best model to score the SB3 way (``--trust-model``).
        """
        if self.rescore_best is None:
            return self.best
        run = self.run
        path = run.best_model_path
        try:
            model = load_sb3_model(path, run.learner, run.to_dict(), trust_model, device=run.device)
        except UntrustedModelError as error:
            raise RunSetupError(str(error)) from None
        except Exception as error:
            logger.warning(f"{path} does not load ({error}): it is replaced at the next evaluation")
            return None
        result = evaluate_on_heldout(
            model, run.config, n_episodes=run.eval_episodes, seed=run.eval_seed
        )
        record = BestModelRecord(
            episode_return=float(result.summary()["episode_return"]["mean"]),
            env_steps=model.num_timesteps // run.timesteps_per_env_step,
            run_id=self.run_id,
            eval_seed=run.eval_seed,
            eval_episodes=run.eval_episodes,
        )
        record.write(run.best_record_path)
        logger.warning(
            f"{path.name} {self.rescore_best}: scored again on evaluation seed {run.eval_seed} "
            f"over {run.eval_episodes} layouts, held-out return {record.episode_return:.6g}"
        )
        return record
