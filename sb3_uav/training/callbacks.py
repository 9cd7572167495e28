"""SB3 callbacks: per-episode UAV metrics, held-out evaluation, crash-safe checkpoints.

Everything is logged through SB3's logger under namespaced keys: ``uav/...`` for training
episodes and ``eval/...`` for the held-out evaluation, so TensorBoard shows both side by side.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from types import FrameType
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.callbacks import BaseCallback
from tqdm import tqdm

from sb3_uav.envs.batch import UAVAoIBatch
from sb3_uav.envs.config import UAVAoIConfig
from sb3_uav.evaluation import (
    EvaluationResult,
    evaluate_on_heldout,
    format_mean_ci,
    format_metric,
)
from sb3_uav.files import write_text_atomic, write_with
from sb3_uav.progress import progress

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


@dataclass(frozen=True)
class BestModelRecord:
    """What ``NAME_best.json`` records of the model beside it (``NAME_best.zip``), written
    with it at every better evaluation: a resume reads it back, so its first evaluations
    compete with the run's true best and a worse model never replaces it.

    :param episode_return: the model's mean held-out return (the score it was chosen on).
    :param env_steps: the env steps at which the run reached it.
    :param run_id: the run it belongs to (``run_id`` of ``NAME.yaml``; None for a run
        recorded before run ids).
    :param eval_seed: the evaluation seed it was scored on.
    :param eval_episodes: the held-out layouts it was scored on.
    """

    episode_return: float
    env_steps: int
    run_id: str | None
    eval_seed: int
    eval_episodes: int

    def write(self, path: str | Path) -> None:
        """Write the record (JSON) to ``path``, atomically."""
        write_text_atomic(path, json.dumps(asdict(self), indent=1) + "\n")

    @classmethod
    def read(cls, path: str | Path) -> BestModelRecord | None:
        """The record of ``path``; None when it is missing or does not read as one."""
        try:
            values = json.loads(Path(path).read_text(encoding="utf-8"))
            record = cls(**values)
        except (OSError, ValueError, TypeError):
            return None
        fields = (record.episode_return, record.env_steps, record.eval_seed, record.eval_episodes)
        if not all(isinstance(value, int | float) for value in fields) or not (
            record.run_id is None or isinstance(record.run_id, str)
        ):
            return None
        return record


class UAVEvalCallback(BaseCallback):
    """Evaluates the model every ``eval_freq`` calls on held-out layouts; logs ``eval/...``.

    Uses :func:`sb3_uav.evaluation.evaluate_on_heldout` (the path heuristics use too) and logs
    ``eval/mean_aoi``, ``eval/mean_energy``, ``eval/collisions``, ``eval/served``,
    ``eval/episode_return`` and their 95% CI half-widths (``eval/mean_aoi_ci95``...), the
    names of the evaluation results.

    :param config: the scenario to evaluate on.
    :param eval_freq: evaluate every this many vector steps (at each multiple of
        ``eval_freq`` x the VecEnv's slots SB3 timesteps, also after a resume); <= 0 disables.
    :param n_eval_episodes: held-out layouts per evaluation.
    :param eval_seed: evaluation seed (layouts from ``EVAL_SEED_OFFSET + eval_seed``).
    :param observation_fn: builds the model's input from the core (``None``: the one of the
        view the model reads, ``sb3_uav.evaluation.check_model``).
    :param best_model_path: if given, the model with the best mean return is saved there,
        and its :class:`BestModelRecord` beside it (``.json`` instead of ``.zip``).
    :param on_result: called with ``(num_timesteps, result)`` after each evaluation; returning
        False stops training (used by the Optuna pruner).
    :param best: the best so far of a resumed run (its ``NAME_best.json``): an evaluation
        replaces the best model only when it beats this score.
    :param run_id: the run, recorded in the best model's record.
    :param timesteps_per_env_step: SB3 timesteps per env step (the record counts env steps).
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
        best: BestModelRecord | None = None,
        run_id: str | None = None,
        timesteps_per_env_step: int = 1,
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
        self.run_id = run_id
        self.timesteps_per_env_step = timesteps_per_env_step
        self.best = best
        self.best_episode_return = best.episode_return if best is not None else -np.inf
        self.last_result: EvaluationResult | None = None
        self.history: list[tuple[int, dict[str, dict[str, float]]]] = []

    def _on_training_start(self) -> None:
        # On the grid of an uninterrupted run: a resumed run (its call count restarted at
        # 0) evaluates at the next multiple of eval_freq vector steps, not eval_freq after
        # the checkpoint.
        self._period = self.num_timesteps // self._period_timesteps()

    def _period_timesteps(self) -> int:
        return max(self.eval_freq, 1) * self.training_env.num_envs

    def _on_step(self) -> bool:
        if self.eval_freq <= 0:
            return True
        period = self.num_timesteps // self._period_timesteps()
        if period == getattr(self, "_period", 0):
            return True
        self._period = period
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
            self.best = BestModelRecord(
                episode_return=float(episode_return),
                env_steps=self.num_timesteps // self.timesteps_per_env_step,
                run_id=self.run_id,
                eval_seed=self.eval_seed,
                eval_episodes=self.n_eval_episodes,
            )
            if self.best_model_path is not None:
                # The model first: a record never claims more than the zip beside it scores.
                write_with(self.best_model_path, self.model.save)
                self.best.write(self.best_model_path.with_suffix(".json"))
        self.logger.dump(self.num_timesteps)
        if self.on_result is not None:
            return bool(self.on_result(self.num_timesteps, result))
        return True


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


class EnvStepProgressBar(BaseCallback):
    """A progress bar in env steps (one env step moves the N UAVs of one env copy once), the
    console's one unit: SB3's own bar counts its timesteps, whose meaning varies by learner.

    :param total_env_steps: the run's budget in env steps.
    :param timesteps_per_env_step: SB3 timesteps per env step (``slots_per_env``).
    """

    def __init__(self, total_env_steps: int, timesteps_per_env_step: int) -> None:
        super().__init__()
        self.total_env_steps = total_env_steps
        self.timesteps_per_env_step = timesteps_per_env_step
        self.bar: Any = None

    def _on_training_start(self) -> None:
        self.bar = progress(
            total=self.total_env_steps,
            initial=self.num_timesteps // self.timesteps_per_env_step,
            unit=" env steps",
            unit_scale=True,
            dynamic_ncols=True,
        )

    def _on_step(self) -> bool:
        done = min(self.num_timesteps // self.timesteps_per_env_step, self.total_env_steps)
        self.bar.update(done - self.bar.n)
        return True

    def _on_training_end(self) -> None:
        if self.bar is not None:
            self.bar.close()


class EvaluationPrinter:
    """An ``on_eval`` hook of :func:`sb3_uav.training.trainer.train` printing one line per held-out
    evaluation: env steps, mean AoI and return with their 95% CIs, and the best return so far
    (above a progress bar, if one is shown).

    :param timesteps_per_env_step: SB3 timesteps per env step (``slots_per_env``).
    :param print_fn: where the lines go (default: ``tqdm.write``, which keeps a bar intact).
    """

    def __init__(
        self, timesteps_per_env_step: int, print_fn: Callable[[str], None] | None = None
    ) -> None:
        self.timesteps_per_env_step = timesteps_per_env_step
        self.print_fn = print_fn or tqdm.write
        self.best = -math.inf

    def restore_best(self, episode_return: float) -> None:
        """Start from the best return of a resumed run's earlier part (its ``NAME_best.json``),
        so the lines show the run's true best, not the best since the resume."""
        self.best = max(self.best, float(episode_return))

    def __call__(self, num_timesteps: int, result: EvaluationResult) -> bool:
        summary = result.summary()
        value = summary["episode_return"]["mean"]
        self.best = max(self.best, value)
        self.print_fn(
            f"eval at {num_timesteps // self.timesteps_per_env_step:,} env steps: "
            f"mean AoI {format_mean_ci('mean_aoi', summary['mean_aoi'])}, "
            f"return {format_mean_ci('episode_return', summary['episode_return'])} "
            f"(best {format_metric('episode_return', self.best)}; {result.n_episodes} layouts)"
        )
        return True


DEFAULT_MAX_LOSS = 1e10
"""A loss above this counts as diverged. Losses of converging runs stay far below it: the
reward is at most a few hundred per slot here, so ``|Q| <= max|r| / (1 - gamma)``."""


class TrainingDiverged(RuntimeError):
    """Training diverged (the message says how): it stops at once and writes no model."""


class DivergenceGuard(BaseCallback):
    """Raises :class:`TrainingDiverged` once training diverges, before a NaN reaches the env.

    Checked at the start of every rollout after new gradient steps: the last recorded
    ``train/*_loss`` values (non-finite or above ``max_loss``) and the actor's parameters
    (non-finite), so the NaN actions of a broken actor are never stepped.

    :param max_loss: the largest absolute loss accepted.
    """

    LOSS_KEYS = ("train/critic_loss", "train/actor_loss")

    def __init__(self, max_loss: float = DEFAULT_MAX_LOSS) -> None:
        super().__init__()
        self.max_loss = max_loss
        self._checked_updates = -1

    def _on_rollout_start(self) -> None:
        updates = getattr(self.model, "_n_updates", 0)
        if updates == self._checked_updates:
            return
        self._checked_updates = updates
        for key in self.LOSS_KEYS:
            value = self.logger.name_to_value.get(key)
            if value is not None and not abs(float(value)) <= self.max_loss:
                raise TrainingDiverged(
                    f"{key} = {float(value):.6g} after {self.num_timesteps} timesteps "
                    f"(limit {self.max_loss:.3g}) with learning_rate = "
                    f"{getattr(self.model, 'learning_rate', '?')}: lower it"
                )
        actor = getattr(self.model, "actor", None)
        if actor is None:
            actor = self.model.policy
        parameters = th.nn.utils.parameters_to_vector(actor.parameters())
        if not bool(th.isfinite(parameters).all()):
            raise TrainingDiverged(
                f"non-finite actor parameters after {self.num_timesteps} timesteps"
            )

    def _on_step(self) -> bool:
        return True
