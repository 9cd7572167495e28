"""SB3 callbacks: per-episode UAV metrics, held-out evaluation, crash-safe checkpoints.

Everything is logged through SB3's logger under namespaced keys: ``uav/...`` for training
episodes and ``eval/...`` for the held-out evaluation, so TensorBoard shows both side by side.
"""

from __future__ import annotations

import json
import os
import re
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from sb3_uav.envs.batch import UAVAoIBatch
from sb3_uav.envs.config import UAVAoIConfig
from sb3_uav.evaluation import EvaluationResult, evaluate_on_heldout

EPISODE_METRICS = ("mean_aoi", "mean_energy", "collisions", "served")
"""Keys logged per finished episode under ``uav/`` and per evaluation under ``eval/``: the
names of :data:`sb3_uav.evaluation.METRICS`, as the results and their CSV columns spell them."""


class UAVMetricsCallback(BaseCallback):
    """Logs ``uav/mean_aoi``, ``uav/mean_energy``, ``uav/collisions``, ``uav/served`` per
    finished training episode (averaged by SB3's logger over each logging interval).

    Works with the parameter-sharing VecEnv (``slots_per_env`` = N slots per env copy, each
    info holding that UAV's scalars) and with the centralized env (one slot per copy, infos
    holding arrays over the UAVs). ``mean_aoi`` is the episode's mean AoI over slots and SNs,
    ``mean_energy`` its mean ``C_n / C_max`` over slots and UAVs, ``collisions`` its colliding
    UAV-slots and ``served`` its completed uploads, the same definitions as the evaluation.

    :param slots_per_env: VecEnv slots per env copy (N for the parameter-sharing view, 1 for
        the centralized one).
    """

    def __init__(self, slots_per_env: int, verbose: int = 0) -> None:
        super().__init__(verbose)
        if slots_per_env < 1:
            raise ValueError(f"slots_per_env must be >= 1, got {slots_per_env}")
        self.slots_per_env = slots_per_env
        self.episodes_logged = 0

    def _init_callback(self) -> None:
        num_slots = self.training_env.num_envs
        if num_slots % self.slots_per_env:
            raise ValueError(
                f"the VecEnv has {num_slots} slots, not a multiple of slots_per_env="
                f"{self.slots_per_env}"
            )
        self._sums = {
            key: np.zeros(num_slots) for key in ("aoi", "energy", "uavs", *EPISODE_METRICS[2:])
        }
        self._steps = np.zeros(num_slots)

    def _on_step(self) -> bool:
        infos: list[dict[str, Any]] = self.locals["infos"]
        dones = np.asarray(self.locals["dones"], dtype=bool)
        sums = self._sums
        for slot, info in enumerate(infos):
            sums["aoi"][slot] += info["mean_aoi"]
            sums["energy"][slot] += np.sum(info["energy"])
            sums["uavs"][slot] += np.size(info["energy"])
            sums["collisions"][slot] += np.sum(info["collided"])
            sums["served"][slot] += np.sum(info["served"])
        self._steps += 1
        # The slots of one copy share its episode and finish together.
        finished = dones.reshape(-1, self.slots_per_env)[:, 0]
        if finished.any():
            per_copy = {k: v.reshape(-1, self.slots_per_env) for k, v in sums.items()}
            steps = self._steps.reshape(-1, self.slots_per_env)[:, 0]
            for copy in np.flatnonzero(finished):
                self.logger.record_mean("uav/mean_aoi", per_copy["aoi"][copy, 0] / steps[copy])
                self.logger.record_mean(
                    "uav/mean_energy", per_copy["energy"][copy].sum() / per_copy["uavs"][copy].sum()
                )
                self.logger.record_mean("uav/collisions", per_copy["collisions"][copy].sum())
                self.logger.record_mean("uav/served", per_copy["served"][copy].sum())
                self.episodes_logged += 1
            done_slots = np.repeat(finished, self.slots_per_env)
            for values in sums.values():
                values[done_slots] = 0.0
            self._steps[done_slots] = 0
        return True


class UAVEvalCallback(BaseCallback):
    """Evaluates the model every ``eval_freq`` calls on held-out layouts; logs ``eval/...``.

    Uses :func:`sb3_uav.evaluation.evaluate_on_heldout` (the path heuristics use too) and logs
    ``eval/mean_aoi``, ``eval/mean_energy``, ``eval/collisions``, ``eval/served``,
    ``eval/episode_return`` and their 95% CI half-widths (``eval/mean_aoi_ci95``...), the
    names of the evaluation results.

    :param config: the scenario to evaluate on.
    :param eval_freq: evaluate every this many callback calls (vector steps); <= 0 disables.
    :param n_eval_episodes: held-out layouts per evaluation.
    :param eval_seed: evaluation seed (layouts from ``EVAL_SEED_OFFSET + eval_seed``).
    :param observation_fn: builds the model's input from the core (``None``: local obs).
    :param best_model_path: if given, the model with the best mean return is saved there.
    :param on_result: called with ``(num_timesteps, result)`` after each evaluation; returning
        False stops training (used by the Optuna pruner).
    """

    def __init__(
        self,
        config: UAVAoIConfig,
        eval_freq: int,
        n_eval_episodes: int = 20,
        eval_seed: int = 0,
        observation_fn: Callable[[UAVAoIBatch], np.ndarray] | None = None,
        best_model_path: str | Path | None = None,
        on_result: Callable[[int, EvaluationResult], bool] | None = None,
        verbose: int = 0,
    ) -> None:
        super().__init__(verbose)
        self.config = config
        self.eval_freq = eval_freq
        self.n_eval_episodes = n_eval_episodes
        self.eval_seed = eval_seed
        self.observation_fn = observation_fn
        self.best_model_path = Path(best_model_path) if best_model_path else None
        self.on_result = on_result
        self.best_episode_return = -np.inf
        self.last_result: EvaluationResult | None = None
        self.history: list[tuple[int, dict[str, dict[str, float]]]] = []

    def _on_step(self) -> bool:
        if self.eval_freq <= 0 or self.n_calls % self.eval_freq:
            return True
        return self.evaluate()

    def evaluate(self) -> bool:
        """Run one evaluation now and log it; returns whether training should go on."""
        result = evaluate_on_heldout(
            self.model,
            self.config,
            n_episodes=self.n_eval_episodes,
            seed=self.eval_seed,
            observation_fn=self.observation_fn,
        )
        summary = result.summary()
        self.last_result = result
        self.history.append((self.num_timesteps, summary))
        for metric in (*EPISODE_METRICS, "episode_return"):
            self.logger.record(f"eval/{metric}", summary[metric]["mean"])
            self.logger.record(f"eval/{metric}_ci95", summary[metric]["ci95"])
        episode_return = summary["episode_return"]["mean"]
        if episode_return > self.best_episode_return:
            self.best_episode_return = episode_return
            if self.best_model_path is not None:
                self.model.save(self.best_model_path)
        self.logger.dump(self.num_timesteps)
        if self.on_result is not None:
            return bool(self.on_result(self.num_timesteps, result))
        return True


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

    :param save_freq: checkpoint every this many callback calls (vector steps).
    :param save_path: folder for the files of :func:`checkpoint_files`.
    :param name_prefix: file name prefix.
    :param keep: number of most recent checkpoints kept (>= 1).
    :param cpu_seconds_before: CPU seconds the run spent before this process (those of the
        checkpoint it resumed from): each checkpoint records them plus this process's.
    """

    def __init__(
        self,
        save_freq: int,
        save_path: str | Path,
        name_prefix: str = "model",
        keep: int = 2,
        cpu_seconds_before: float = 0.0,
    ) -> None:
        super().__init__()
        if save_freq < 1 or keep < 1:
            raise ValueError(f"save_freq and keep must be >= 1, got {save_freq}, {keep}")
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
        if self.n_calls % self.save_freq == 0:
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
        files = checkpoint_files(self.save_path, self.name_prefix, self.model.num_timesteps)
        if getattr(self.model, "replay_buffer", None) is not None:
            temporary = files.replay_buffer.with_suffix(".pkl.tmp")
            self.model.save_replay_buffer(temporary)
            os.replace(temporary, files.replay_buffer)
        state = env_rng_state(self.training_env)
        if state is not None:
            temporary = files.env_rng.with_suffix(".json.tmp")
            temporary.write_text(json.dumps(state), encoding="utf-8")
            os.replace(temporary, files.env_rng)
        cpu_seconds = self.cpu_seconds_before + time.process_time() - self._cpu_start
        temporary = files.progress.with_suffix(".json.tmp")
        temporary.write_text(json.dumps({"cpu_seconds": cpu_seconds}), encoding="utf-8")
        os.replace(temporary, files.progress)
        temporary = files.model.with_suffix(".tmp.zip")
        self.model.save(temporary)
        os.replace(temporary, files.model)
        self._prune()
        return files.model

    def _prune(self) -> None:
        checkpoints = list_checkpoints(self.save_path, self.name_prefix)
        for steps, _ in checkpoints[: -self.keep]:
            for path in checkpoint_files(self.save_path, self.name_prefix, steps):
                path.unlink(missing_ok=True)


class StopOnSignal(BaseCallback):
    """Stops training at the next step once :meth:`request` was called.

    ``request`` is a signal handler (``signal.signal(signal.SIGTERM, stop.request)``): it only
    records the signal, so training stops between two steps, never inside a gradient update
    or a checkpoint write, and the caller then writes a checkpoint as for Ctrl-C.
    """

    def __init__(self) -> None:
        super().__init__()
        self.signum: int | None = None

    def request(self, signum: int, frame: FrameType | None = None) -> None:
        """Ask training to stop (the signal handler)."""
        self.signum = signum

    def _on_step(self) -> bool:
        return self.signum is None


@dataclass(frozen=True)
class CheckpointFiles:
    """The files of the checkpoint at one step count (``<prefix>_<steps>_steps.zip`` ...).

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


def checkpoint_files(save_path: str | Path, name_prefix: str, steps: int) -> CheckpointFiles:
    """The paths of the checkpoint of ``name_prefix`` at ``steps`` timesteps in ``save_path``."""
    folder = Path(save_path)
    return CheckpointFiles(
        model=folder / f"{name_prefix}_{steps}_steps.zip",
        replay_buffer=folder / f"{name_prefix}_replay_buffer_{steps}_steps.pkl",
        env_rng=folder / f"{name_prefix}_env_rng_{steps}_steps.json",
        progress=folder / f"{name_prefix}_progress_{steps}_steps.json",
    )


def checkpoint_cpu_seconds(save_path: str | Path, name_prefix: str, steps: int) -> float | None:
    """The CPU seconds the run had spent when it wrote its checkpoint at ``steps``, summed
    over the processes that trained it (a resumed run adds its own); None for a checkpoint
    without that record (written by an older sb3-uav) or one that does not read."""
    path = checkpoint_files(save_path, name_prefix, steps).progress
    try:
        value = json.loads(path.read_text(encoding="utf-8"))["cpu_seconds"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return float(value) if isinstance(value, int | float) and value >= 0 else None


def list_checkpoints(save_path: str | Path, name_prefix: str) -> list[tuple[int, Path]]:
    """``(steps, model zip)`` of the complete checkpoints in ``save_path``, oldest first."""
    pattern = re.compile(rf"^{re.escape(name_prefix)}_(\d+)_steps\.zip$")
    found = []
    for path in Path(save_path).glob(f"{name_prefix}_*_steps.zip"):
        match = pattern.match(path.name)
        if match:
            found.append((int(match.group(1)), path))
    return sorted(found)


def latest_checkpoint(save_path: str | Path, name_prefix: str) -> tuple[Path, Path | None] | None:
    """The newest complete checkpoint: ``(model zip, replay buffer or None)``, or None."""
    checkpoints = list_checkpoints(save_path, name_prefix)
    if not checkpoints:
        return None
    steps, model_path = checkpoints[-1]
    buffer = checkpoint_files(save_path, name_prefix, steps).replay_buffer
    return model_path, buffer if buffer.exists() else None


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
