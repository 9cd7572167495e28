"""Checkpoints: the files of a checkpoint, listing them, writing them atomically, the env's
RNG state, and the settings check of a resumed run against its record (``NAME.yaml``). What a
resume does with them is decided in :mod:`sb3_uav.training.resume`.
"""

from __future__ import annotations

import hashlib
import json
import logging
import re
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

from sb3_uav.envs.config import UAVAoIConfig
from sb3_uav.envs.validation import check_positive_int
from sb3_uav.files import write_text_atomic, write_with
from sb3_uav.learners.model_zip import first_line
from sb3_uav.training.run import RESUMABLE_SETTINGS, RunSetupError, TrainingRun, upgrade_record

logger = logging.getLogger(__name__)

RUN_ID_KEY = "run_id"
"""The key of ``NAME.yaml`` naming the run (a fresh id per fresh run), also recorded in each
of its checkpoints."""


class SafeCheckpointCallback(BaseCallback):
    """Saves the model, its replay buffer and the env's RNG state every ``save_freq`` calls,
    crash-safely.

    A checkpoint is written at the end of the rollout in which it falls due, after SB3 has
    stored the step's transitions, so its step count equals the transitions in its buffer
    (SB3 calls ``on_step`` before storing). Each file is written to a temporary name and
    renamed into place, the model last, so a checkpoint zip exists only when its replay
    buffer and env RNG state are complete: :func:`latest_checkpoint` never picks a
    half-written one. The env RNG state (:func:`env_rng_state`, the generator that draws
    every layout) lets a resumed run draw the layouts the uninterrupted run would have drawn
    instead of replaying its first ones. ``keep`` bounds how many checkpoints stay on disk
    (replay buffers are large).

    :param save_freq: checkpoint every this many callback calls (vector steps); 0: no
        periodic checkpoint, only those :meth:`save_interrupted` (an interrupt) or
        :meth:`save` writes.
    :param save_path: folder for the files of :func:`checkpoint_files`.
    :param name_prefix: file name prefix.
    :param keep: number of most recent checkpoints kept (>= 1).
    :param cpu_seconds_before: CPU seconds the run spent before this process (those of the
        checkpoint it resumed from): each checkpoint records them plus this process's.
    :param run_id: the run the checkpoints belong to (``run_id`` of ``NAME.yaml``), recorded
        in each checkpoint's progress file: a resume uses only its own run's checkpoints.
    :param timesteps_per_env_step: SB3 timesteps per env step (the learner's VecEnv slots per
        env copy, ``sb3_uav.learners.registry.slots_per_env``): the file names count env steps.
    """

    def __init__(
        self,
        save_freq: int,
        save_path: str | Path,
        name_prefix: str = "model",
        keep: int = 2,
        cpu_seconds_before: float = 0.0,
        run_id: str | None = None,
        timesteps_per_env_step: int = 1,
    ) -> None:
        super().__init__()
        self.run_id = run_id
        self.timesteps_per_env_step = check_positive_int(
            timesteps_per_env_step, "timesteps_per_env_step"
        )
        if save_freq < 0 or keep < 1:
            raise ValueError(f"save_freq must be >= 0 and keep >= 1, got {save_freq}, {keep}")
        self.save_freq = save_freq
        self.save_path = Path(save_path)
        self.name_prefix = name_prefix
        self.keep = keep
        self.cpu_seconds_before = float(cpu_seconds_before)
        self._cpu_start = time.process_time()
        self._due = False
        self._stored_timesteps = 0

    def _on_training_start(self) -> None:
        self._stored_timesteps = self.num_timesteps

    def _on_step(self) -> bool:
        if self.save_freq and self.n_calls % self.save_freq == 0:
            self._due = True
        return True

    def _on_rollout_end(self) -> None:
        self._stored_timesteps = self.num_timesteps
        if self._due:
            self._due = False
            self.save()

    def save_interrupted(self) -> Path:
        """Checkpoint after an interrupt: a step whose transitions SB3 had not stored yet is
        dropped from the step count too, so resuming repeats it rather than skipping it."""
        self.model.num_timesteps = self._stored_timesteps
        return self.save()

    def save(self) -> Path:
        """Write a checkpoint of the current model, buffer and env RNG now; return the model
        path."""
        self.save_path.mkdir(parents=True, exist_ok=True)
        files = checkpoint_files(
            self.save_path, self.name_prefix, self.model.num_timesteps, self.timesteps_per_env_step
        )
        model = self.model
        if isinstance(model, OffPolicyAlgorithm) and model.replay_buffer is not None:
            write_with(files.replay_buffer, model.save_replay_buffer)
        state = env_rng_state(self.training_env)
        if state is not None:
            write_text_atomic(files.env_rng, json.dumps(state))
        cpu_seconds = self.cpu_seconds_before + time.process_time() - self._cpu_start
        progress: dict[str, Any] = {"cpu_seconds": cpu_seconds}
        if self.run_id is not None:
            progress["run_id"] = self.run_id
        if files.replay_buffer.exists():
            # The buffer is a pickle: the manifest's hash lets a resume refuse one that is not
            # the buffer this run wrote, before unpickling it.
            progress["replay_buffer_sha256"] = file_sha256(files.replay_buffer)
        write_text_atomic(files.progress, json.dumps(progress))
        write_with(files.model, self.model.save)
        self._prune()
        return files.model

    def _prune(self) -> None:
        per_step = self.timesteps_per_env_step
        checkpoints = list_checkpoints(self.save_path, self.name_prefix, per_step)
        for steps, _ in checkpoints[: -self.keep]:
            for path in checkpoint_files(self.save_path, self.name_prefix, steps, per_step):
                path.unlink(missing_ok=True)


@dataclass(frozen=True)
class CheckpointFiles:
    """The files of the checkpoint at one step count (``<prefix>_<E>_env_steps.zip`` ...,
    ``E`` in env steps).

    :param model: the model zip, written last: the checkpoint exists once it does.
    :param replay_buffer: the replay buffer pickle.
    :param env_rng: the env RNG state (JSON, :func:`env_rng_state`).
    :param progress: the run's CPU seconds up to the checkpoint (JSON ``{"cpu_seconds": s}``,
        :func:`checkpoint_cpu_seconds`), over all the processes that trained it.
    """

    model: Path
    replay_buffer: Path
    env_rng: Path
    progress: Path

    def __iter__(self) -> Iterator[Path]:
        return iter((self.model, self.replay_buffer, self.env_rng, self.progress))


def checkpoint_files(
    save_path: str | Path, name_prefix: str, steps: int, timesteps_per_env_step: int
) -> CheckpointFiles:
    """The paths of the checkpoint of ``name_prefix`` at ``steps`` SB3 timesteps in
    ``save_path``, named by its env steps (``steps // timesteps_per_env_step``), the unit of
    the console: ``run_8000_env_steps.zip``, ``run_replay_buffer_8000_env_steps.pkl``, ..."""
    folder = Path(save_path)
    env_steps = steps // timesteps_per_env_step
    return CheckpointFiles(
        model=folder / f"{name_prefix}_{env_steps}_env_steps.zip",
        replay_buffer=folder / f"{name_prefix}_replay_buffer_{env_steps}_env_steps.pkl",
        env_rng=folder / f"{name_prefix}_env_rng_{env_steps}_env_steps.json",
        progress=folder / f"{name_prefix}_progress_{env_steps}_env_steps.json",
    )


def file_sha256(path: Path) -> str:
    """The SHA-256 of a file's bytes, in hex."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def read_progress(path: Path) -> dict[str, Any]:
    """A checkpoint's progress file (its manifest: CPU seconds, run id, buffer hash) as a
    mapping; empty when it is missing, does not read or holds no mapping (written by an older
    sb3-uav, or damaged)."""
    try:
        values = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return values if isinstance(values, dict) else {}


def checkpoint_cpu_seconds(
    save_path: str | Path, name_prefix: str, steps: int, timesteps_per_env_step: int
) -> float | None:
    """The CPU seconds the run had spent when it wrote its checkpoint at ``steps`` timesteps,
    summed over the processes that trained it (a resumed run adds its own); None for a
    checkpoint without that record (written by an older sb3-uav) or one that does not read."""
    path = checkpoint_files(save_path, name_prefix, steps, timesteps_per_env_step).progress
    return progress_cpu_seconds(read_progress(path))


def progress_cpu_seconds(progress: dict[str, Any]) -> float | None:
    """The CPU seconds a checkpoint's progress file (:func:`read_progress`) records; None when
    it records none or no count of seconds."""
    value = progress.get("cpu_seconds")
    return float(value) if isinstance(value, int | float) and value >= 0 else None


def list_checkpoints(
    save_path: str | Path, name_prefix: str, timesteps_per_env_step: int
) -> list[tuple[int, Path]]:
    """``(SB3 timesteps, model zip)`` of the complete checkpoints in ``save_path``, oldest
    first (their names count env steps: :func:`checkpoint_files`)."""
    pattern = re.compile(rf"^{re.escape(name_prefix)}_(\d+)_env_steps\.zip$")
    found = []
    for path in Path(save_path).glob(f"{name_prefix}_*_env_steps.zip"):
        match = pattern.match(path.name)
        if match:
            found.append((int(match.group(1)) * timesteps_per_env_step, path))
    return sorted(found)


def latest_checkpoint(
    save_path: str | Path, name_prefix: str, timesteps_per_env_step: int
) -> tuple[Path, Path | None] | None:
    """The newest complete checkpoint: ``(model zip, replay buffer or None)``, or None."""
    checkpoints = list_checkpoints(save_path, name_prefix, timesteps_per_env_step)
    if not checkpoints:
        return None
    steps, model_path = checkpoints[-1]
    buffer = checkpoint_files(save_path, name_prefix, steps, timesteps_per_env_step).replay_buffer
    return model_path, buffer if buffer.exists() else None


class UnloadableCheckpoint(Exception):
    """A checkpoint (or final model) whose files do not load (the message says which and
    why): a resume tries an older one."""


@dataclass(frozen=True)
class SavedCheckpoint:
    """One complete checkpoint of ``NAME_checkpoints/`` and its manifest, read once.

    :param env_steps: its step count in env steps (its files' names count them).
    :param files: its files.
    :param run_id: the run it records (None: none, written by an older sb3-uav).
    :param cpu_seconds: the run's CPU seconds up to it (None: not recorded).
    :param buffer_sha256: the hash of its replay buffer (None: not recorded).
    :param has_buffer: whether its replay buffer file is there.
    """

    env_steps: int
    files: CheckpointFiles
    run_id: str | None
    cpu_seconds: float | None
    buffer_sha256: str | None
    has_buffer: bool

    @classmethod
    def read(cls, folder: Path, name: str, env_steps: int) -> SavedCheckpoint:
        """The checkpoint of run ``name`` at ``env_steps`` in ``folder``, its manifest read."""
        files = checkpoint_files(folder, name, env_steps, 1)
        progress = read_progress(files.progress)
        run_id, digest = progress.get("run_id"), progress.get("replay_buffer_sha256")
        return cls(
            env_steps=env_steps,
            files=files,
            run_id=run_id if isinstance(run_id, str) else None,
            cpu_seconds=progress_cpu_seconds(progress),
            buffer_sha256=digest if isinstance(digest, str) else None,
            has_buffer=files.replay_buffer.exists(),
        )


def check_buffer_hash(checkpoint: SavedCheckpoint) -> None:
    """Refuse (as not loading: an older checkpoint is tried) a checkpoint whose replay buffer
    is not the one its manifest records, before the pickle is loaded. One whose manifest
    records no hash (written by an older sb3-uav) is loaded with a warning."""
    files = checkpoint.files
    if checkpoint.buffer_sha256 is None:
        logger.warning(
            f"checkpoint {files.model} records no hash of its replay buffer (an older "
            "sb3-uav): it is loaded unchecked"
        )
        return
    if file_sha256(files.replay_buffer) != checkpoint.buffer_sha256:
        raise UnloadableCheckpoint(
            f"its replay buffer {files.replay_buffer.name} is not the one it recorded (its "
            "SHA-256 differs): refused unloaded"
        )


def read_env_rng(files: CheckpointFiles) -> dict[str, Any] | None:
    """A checkpoint's env RNG state (None, said, for one of an older sb3-uav without it)."""
    if not files.env_rng.exists():
        logger.warning(
            f"checkpoint {files.model} has no env RNG state (written by an older sb3-uav): "
            "the env's layouts are drawn from a seed derived from the run seed and the "
            "checkpoint's steps"
        )
        return None
    try:
        state = json.loads(files.env_rng.read_text(encoding="utf-8"))
        check_rng_state(state)
    except (OSError, ValueError) as error:
        raise UnloadableCheckpoint(
            f"its env RNG state {files.env_rng.name} does not load ({first_line(error)})"
        ) from error
    return state if isinstance(state, dict) else None


def _rng_core(env: Any) -> Any:
    # The native VecEnv (sb3_uav.vec_env.UAVVecEnv) steps every copy in one UAVAoIBatch whose
    # np_random draws every layout and wind; other VecEnvs have no such single generator.
    core = getattr(getattr(env, "unwrapped", env), "core", None)
    return core if isinstance(getattr(core, "np_random", None), np.random.Generator) else None


def env_rng_state(env: Any) -> dict[str, Any] | None:
    """The state of the generator drawing ``env``'s layouts (JSON-ready), or None.

    :param env: a VecEnv; only the native one (``env.unwrapped.core.np_random``) has one
        generator for all its copies.
    """
    core = _rng_core(env)
    return None if core is None else core.np_random.bit_generator.state


def set_env_rng_state(env: Any, state: dict[str, Any]) -> None:
    """Restore a state of :func:`env_rng_state`: ``env``'s next draws continue from it.

    :param env: a VecEnv with one generator (ValueError otherwise).
    :param state: the saved state (ValueError if it is not one of that generator).
    """
    core = _rng_core(env)
    if core is None:
        raise ValueError(f"{type(env).__name__} has no single env generator to restore")
    check_rng_state(state, core.np_random.bit_generator)
    core.np_random.bit_generator.state = state


def check_rng_state(state: Any, bit_generator: np.random.BitGenerator | None = None) -> None:
    """ValueError unless ``state`` is a state ``bit_generator`` (default PCG64) accepts.

    :param state: e.g. read from a checkpoint's env RNG file.
    :param bit_generator: the generator it is meant for (left unchanged).
    """
    kind = type(bit_generator) if bit_generator is not None else np.random.PCG64
    if not isinstance(state, dict) or state.get("bit_generator") != kind.__name__:
        raise ValueError(f"not a {kind.__name__} generator state")
    try:
        kind().state = state
    except (TypeError, ValueError, KeyError) as error:
        raise ValueError(f"not a {kind.__name__} generator state: {error}") from None


def resume_settings_note(run: TrainingRun, recorded: dict[str, Any] | None) -> str | None:
    """RunSetupError listing each setting of ``run`` that differs from ``recorded`` (recorded
    vs given) unless all are in :data:`RESUMABLE_SETTINGS`; else the line to say: those
    changes, or that there is no record to check against (None: nothing to say).

    :param run: the run about to be resumed.
    :param recorded: its record (``NAME.yaml`` as read), None when there is none.
    """
    if recorded is None:
        return (
            f"{run.config_path} is missing: the settings given cannot be checked against "
            "those the checkpoints were trained with"
        )
    if "algo" not in recorded:
        raise RunSetupError(f"{run.config_path} is not an sb3-uav run configuration")
    # The run id names the run; it is no setting to compare. A record without eval_seed is
    # of a run evaluated on seed 0 (TrainingRun.from_dict), recorded only when not 0 then;
    # checkpoint_freq null is how runs before 0 recorded "no periodic checkpoints".
    recorded = {key: value for key, value in recorded.items() if key != RUN_ID_KEY}
    recorded.setdefault("eval_seed", 0)
    if "checkpoint_freq" in recorded and recorded["checkpoint_freq"] is None:
        recorded["checkpoint_freq"] = 0
    try:
        # A record of the budget in SB3 timesteps, as runs before env steps wrote it.
        recorded = upgrade_record(recorded)
    except (TypeError, ValueError):
        pass  # compared as it is: its differences are listed
    refused, accepted = resume_differences(recorded, run.to_dict())
    if refused:
        # timesteps is derived from env_steps: no flag of its own.
        allowed = ", ".join(_flag(name) for name in RESUMABLE_SETTINGS if name != "timesteps")
        raise RunSetupError(
            f"cannot resume {run.out}: the recorded configuration {run.config_path} is what "
            "its checkpoints were trained with, and these settings differ (recorded vs "
            "given):\n" + "\n".join(refused) + "\nLeave out the flags that differ (a resume "
            f"reads them from the record) or train to another --out; only {allowed} may change "
            "on resume"
        )
    if not accepted:
        return None
    return (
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
    refused: list[str] = []
    accepted: list[str] = []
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


def resume_seed(seed: int, steps: int) -> int:
    """The seed of torch, numpy and the env when run ``seed`` resumes at ``steps`` timesteps:
    another one per checkpoint, the same on every resume of that checkpoint."""
    return int(np.random.SeedSequence([seed, steps]).generate_state(1)[0])
