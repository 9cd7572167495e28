"""SB3 callbacks: per-episode UAV metrics, held-out evaluation, crash-safe checkpoints.

Everything is logged through SB3's logger under namespaced keys: ``uav/...`` for training
episodes and ``eval/...`` for the held-out evaluation, so TensorBoard shows both side by side.
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from envs.batch import UAVAoIBatch
from envs.config import UAVAoIConfig
from sb3_uav.evaluation import EvaluationResult, evaluate_policy

EPISODE_METRICS = ("aoi_mean", "energy_mean", "collisions", "served")
"""Keys logged per finished episode under ``uav/`` and per evaluation under ``eval/``."""


class UAVMetricsCallback(BaseCallback):
    """Logs ``uav/aoi_mean``, ``uav/energy_mean``, ``uav/collisions``, ``uav/served`` per
    finished training episode (averaged by SB3's logger over each logging interval).

    Works with the parameter-sharing VecEnv (``slots_per_env`` = N slots per env copy, each
    info holding that UAV's scalars) and with the centralized env (one slot per copy, infos
    holding arrays over the UAVs). ``aoi_mean`` is the episode's mean AoI over slots and SNs,
    ``energy_mean`` its mean ``C_n / C_max`` over slots and UAVs, ``collisions`` its colliding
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
            sums["aoi"][slot] += info["aoi_mean"]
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
                self.logger.record_mean("uav/aoi_mean", per_copy["aoi"][copy, 0] / steps[copy])
                self.logger.record_mean(
                    "uav/energy_mean", per_copy["energy"][copy].sum() / per_copy["uavs"][copy].sum()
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

    Uses :func:`sb3_uav.evaluation.evaluate_policy` (the path heuristics use too) and logs
    ``eval/aoi_mean``, ``eval/energy_mean``, ``eval/collisions``, ``eval/served``,
    ``eval/mean_reward`` and their 95% CI half-widths (``eval/aoi_mean_ci95``...).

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
        self.best_mean_reward = -np.inf
        self.last_result: EvaluationResult | None = None
        self.history: list[tuple[int, dict[str, dict[str, float]]]] = []

    def _on_step(self) -> bool:
        if self.eval_freq <= 0 or self.n_calls % self.eval_freq:
            return True
        return self.evaluate()

    def evaluate(self) -> bool:
        """Run one evaluation now and log it; returns whether training should go on."""
        result = evaluate_policy(
            self.model,
            self.config,
            n_episodes=self.n_eval_episodes,
            seed=self.eval_seed,
            observation_fn=self.observation_fn,
        )
        summary = result.summary()
        self.last_result = result
        self.history.append((self.num_timesteps, summary))
        names = {
            "aoi_mean": "mean_aoi",
            "energy_mean": "mean_energy",
            "collisions": "collisions",
            "served": "served",
            "mean_reward": "episode_return",
        }
        for key, metric in names.items():
            self.logger.record(f"eval/{key}", summary[metric]["mean"])
            self.logger.record(f"eval/{key}_ci95", summary[metric]["ci95"])
        mean_reward = summary["episode_return"]["mean"]
        if mean_reward > self.best_mean_reward:
            self.best_mean_reward = mean_reward
            if self.best_model_path is not None:
                self.model.save(self.best_model_path)
        self.logger.dump(self.num_timesteps)
        if self.on_result is not None:
            return bool(self.on_result(self.num_timesteps, result))
        return True


class SafeCheckpointCallback(BaseCallback):
    """Saves the model and its replay buffer every ``save_freq`` calls, crash-safely.

    A checkpoint is written at the end of the rollout in which it falls due, after SB3 has
    stored the step's transitions, so its step count equals the transitions in its buffer
    (SB3 calls ``on_step`` before storing). Each file is written to a temporary name and
    renamed into place, the model last, so a checkpoint zip exists only when its replay
    buffer is complete: :func:`latest_checkpoint` never picks a half-written one. ``keep``
    bounds how many checkpoints stay on disk (replay buffers are large).

    :param save_freq: checkpoint every this many callback calls (vector steps).
    :param save_path: folder for ``<prefix>_<steps>_steps.zip`` and
        ``<prefix>_replay_buffer_<steps>_steps.pkl``.
    :param name_prefix: file name prefix.
    :param keep: number of most recent checkpoints kept (>= 1).
    """

    def __init__(
        self, save_freq: int, save_path: str | Path, name_prefix: str = "model", keep: int = 2
    ) -> None:
        super().__init__()
        if save_freq < 1 or keep < 1:
            raise ValueError(f"save_freq and keep must be >= 1, got {save_freq}, {keep}")
        self.save_freq = save_freq
        self.save_path = Path(save_path)
        self.name_prefix = name_prefix
        self.keep = keep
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
        """Write a checkpoint of the current model and buffer now; return the model path."""
        self.save_path.mkdir(parents=True, exist_ok=True)
        steps = self.model.num_timesteps
        model_path = self.save_path / f"{self.name_prefix}_{steps}_steps.zip"
        buffer_path = self.save_path / f"{self.name_prefix}_replay_buffer_{steps}_steps.pkl"
        if getattr(self.model, "replay_buffer", None) is not None:
            temporary = buffer_path.with_suffix(".pkl.tmp")
            self.model.save_replay_buffer(temporary)
            os.replace(temporary, buffer_path)
        temporary = model_path.with_suffix(".tmp.zip")
        self.model.save(temporary)
        os.replace(temporary, model_path)
        self._prune()
        return model_path

    def _prune(self) -> None:
        checkpoints = list_checkpoints(self.save_path, self.name_prefix)
        for steps, model_path in checkpoints[: -self.keep]:
            model_path.unlink(missing_ok=True)
            buffer = self.save_path / f"{self.name_prefix}_replay_buffer_{steps}_steps.pkl"
            buffer.unlink(missing_ok=True)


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
    buffer = Path(save_path) / f"{name_prefix}_replay_buffer_{steps}_steps.pkl"
    return model_path, buffer if buffer.exists() else None
