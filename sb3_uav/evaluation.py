"""Evaluation of any policy with SB3's ``predict`` over held-out layouts.

``evaluate_policy`` steps all ``n_episodes`` held-out layouts at once on the batched core
(``envs.UAVAoIBatch``), so evaluating 100 episodes costs about as much as a few dozen
single-env episodes. Heuristics (``sb3_uav.heuristics``) and trained SB3 models go through
the same path. An oracle that sees the whole state (``SeesState``, e.g. the full-information
planner ``sb3_uav.planner.PlannerPolicy``) is handed the core instead of the observations.

Held-out layouts: evaluation draws its layouts from the seed ``EVAL_SEED_OFFSET + seed``
while every training seed must lie in ``[0, EVAL_SEED_OFFSET)`` (``check_training_seed``), so
no evaluation layout comes from a seed any training run used.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from gymnasium.utils import seeding
from scipy import stats
from tqdm import tqdm

from envs.batch import UAVAoIBatch
from envs.config import UAVAoIConfig

EVAL_SEED_OFFSET = 1_000_000
"""Training seeds must be < EVAL_SEED_OFFSET; evaluation seeds are EVAL_SEED_OFFSET + seed,
so evaluation layouts come from seeds disjoint from any training seed."""

MAX_ENVS_PER_BATCH = 256
"""Largest number of episodes stepped in one batched core, bounding memory."""

METRICS: dict[str, str] = {
    "mean_aoi": "mean AoI (slots)",
    "mean_energy": "mean energy (C/C_max)",
    "collisions": "collisions (UAV-slots)",
    "episode_return": "return",
    "served": "uploads served",
}
"""Per-episode metrics of an ``EvaluationResult``: field name -> human-readable label."""


class PredictsActions(Protocol):
    """Anything with Stable-Baselines3's ``predict``: a heuristic or a trained model."""

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]: ...


class SeesState(Protocol):
    """An oracle that acts on the whole state of the core, not on observations.

    Such a policy is not deployable (no UAV sees the whole state): it is a reference, as the
    full-information planner. ``evaluate_policy`` recognises it by ``sees_state = True`` and
    calls ``act_on_state(core)`` each slot instead of ``predict``; it must not change the core.
    """

    sees_state: bool

    def act_on_state(self, core: UAVAoIBatch) -> np.ndarray:
        """Normalised velocities ``(B, N, 2)`` for the core's current state."""
        ...


def sees_state(policy: Any) -> bool:
    """Whether ``policy`` is an oracle acting on the core's state (``sees_state = True``).

    :param policy: a policy given to ``evaluate_policy``.
    """
    return getattr(policy, "sees_state", False) is True


def check_training_seed(seed: int) -> int:
    """Return ``seed`` if it may seed training, else raise ValueError.

    Training seeds lie in ``[0, EVAL_SEED_OFFSET)``, disjoint from the evaluation seeds.

    :param seed: a training seed.
    """
    _check_int("training seed", seed)
    if not 0 <= seed < EVAL_SEED_OFFSET:
        raise ValueError(
            f"training seed must be in [0, {EVAL_SEED_OFFSET}) so that it stays disjoint from "
            f"the evaluation seeds (>= EVAL_SEED_OFFSET = {EVAL_SEED_OFFSET}), got {seed}"
        )
    return int(seed)


def evaluation_seed(seed: int) -> int:
    """The environment seed of evaluation run ``seed`` (>= 0): ``EVAL_SEED_OFFSET + seed``.

    :param seed: the evaluation run's seed.
    """
    _check_int("evaluation seed", seed)
    if seed < 0:
        raise ValueError(f"evaluation seed must be an integer >= 0, got {seed}")
    return EVAL_SEED_OFFSET + int(seed)


def confidence_half_width(values: np.ndarray, confidence: float = 0.95) -> float:
    """Half-width of the Student-t confidence interval of the mean of ``values``.

    ``t_{(1 + confidence) / 2, n - 1} * s / sqrt(n)`` with ``s`` the sample standard deviation;
    NaN for fewer than two values (the interval is undefined).

    :param values: a 1-D sample.
    :param confidence: the interval's coverage, in (0, 1).
    """
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    values = np.asarray(values, dtype=np.float64).ravel()
    if values.size < 2:
        return math.nan
    quantile = stats.t.ppf(0.5 + confidence / 2.0, df=values.size - 1)
    return float(quantile * values.std(ddof=1) / math.sqrt(values.size))


@dataclass(frozen=True)
class EvaluationResult:
    """Per-episode metrics of an evaluation (each a read-only float64 array ``(n_episodes,)``).

    :param mean_aoi: AoI averaged over the slots (after each slot's update) and the SNs.
    :param mean_energy: C_n / C_max averaged over the slots and the UAVs.
    :param collisions: colliding UAV-slots (a UAV colliding for one slot counts once).
    :param episode_return: sum over the slots of the team reward.
    :param served: uploads completed in the episode.
    :param seed: the evaluation seed (layouts from ``EVAL_SEED_OFFSET + seed``).
    :param config: the scenario evaluated.
    """

    mean_aoi: np.ndarray
    mean_energy: np.ndarray
    collisions: np.ndarray
    episode_return: np.ndarray
    served: np.ndarray
    seed: int
    config: UAVAoIConfig = field(default_factory=UAVAoIConfig)

    def __post_init__(self) -> None:
        sizes = set()
        for name in METRICS:
            values = np.array(getattr(self, name), dtype=np.float64).ravel()
            values.flags.writeable = False
            object.__setattr__(self, name, values)
            sizes.add(values.size)
        if len(sizes) != 1 or 0 in sizes:
            raise ValueError(
                f"every metric needs the same number (>= 1) of episodes, got sizes {sorted(sizes)}"
            )

    @property
    def n_episodes(self) -> int:
        """Number of episodes evaluated."""
        return self.mean_aoi.size

    def summary(self) -> dict[str, dict[str, float]]:
        """For each metric, its ``mean`` over the episodes and ``ci95``, the half-width of
        the 95% Student-t confidence interval of that mean (NaN for a single episode)."""
        return {
            name: {
                "mean": float(np.mean(getattr(self, name))),
                "ci95": confidence_half_width(getattr(self, name)),
            }
            for name in METRICS
        }

    def to_dict(self) -> dict[str, Any]:
        """A JSON-friendly dict: summary, per-episode values, seed and config (NaN -> None)."""
        summary = {
            name: {key: (None if math.isnan(value) else value) for key, value in entry.items()}
            for name, entry in self.summary().items()
        }
        return {
            "n_episodes": self.n_episodes,
            "seed": self.seed,
            "env_seed": evaluation_seed(self.seed),
            "summary": summary,
            "episodes": {name: getattr(self, name).tolist() for name in METRICS},
            "config": self.config.to_dict(),
        }


def evaluate_policy(
    policy: PredictsActions | SeesState,
    config: UAVAoIConfig | None = None,
    n_episodes: int = 100,
    seed: int = 0,
    observation_fn: Callable[[UAVAoIBatch], np.ndarray] | None = None,
    progress_bar: bool = False,
    deterministic: bool = True,
    max_envs_per_batch: int = MAX_ENVS_PER_BATCH,
) -> EvaluationResult:
    """Run ``n_episodes`` held-out episodes of ``policy`` and collect per-episode metrics.

    The episodes are stepped together, at most ``max_envs_per_batch`` at a time, on
    ``UAVAoIBatch`` cores that share one generator seeded with ``EVAL_SEED_OFFSET + seed``
    (so the first batch is exactly ``reset(seed=EVAL_SEED_OFFSET + seed)``). Each slot the
    observations ``(B, N, d)`` are flattened env-copy-major to ``(B * N, d)`` for
    ``policy.predict`` and its actions reshaped back to ``(B, N, 2)``. A policy with
    ``sees_state = True`` (``SeesState``, an oracle) gets ``policy.act_on_state(core)``
    instead and must return ``(B, N, 2)``; ``observation_fn`` and ``deterministic`` are then
    unused.

    :param policy: anything with SB3's ``predict`` (heuristic or trained model), or an
        oracle with ``sees_state = True`` and ``act_on_state(core)``.
    :param config: the scenario; ``None`` uses the defaults.
    :param n_episodes: number of held-out episodes (>= 1).
    :param seed: evaluation seed (>= 0); the same seed gives the same layouts and results.
    :param observation_fn: ``observation_fn(core) -> (B, N, d)`` builds the policy's input
        from the core's state after each reset and step; ``None`` uses the local observations
        (``core.observe()``).
    :param progress_bar: show a tqdm bar over the slots stepped.
    :param deterministic: passed to ``policy.predict``.
    :param max_envs_per_batch: largest batch of episodes stepped at once (>= 1).
    """
    config = config if config is not None else UAVAoIConfig()
    if not isinstance(config, UAVAoIConfig):
        raise ValueError(f"config must be a UAVAoIConfig, got {type(config).__name__}")
    _check_int("n_episodes", n_episodes)
    if n_episodes < 1:
        raise ValueError(f"n_episodes must be an integer >= 1, got {n_episodes}")
    _check_int("max_envs_per_batch", max_envs_per_batch)
    if max_envs_per_batch < 1:
        raise ValueError(f"max_envs_per_batch must be an integer >= 1, got {max_envs_per_batch}")
    rng, _ = seeding.np_random(evaluation_seed(seed))

    full, rest = divmod(int(n_episodes), int(max_envs_per_batch))
    batch_sizes = [max_envs_per_batch] * full + ([rest] if rest else [])
    parts: dict[str, list[np.ndarray]] = {name: [] for name in METRICS}
    with tqdm(
        total=len(batch_sizes) * config.episode_length,
        disable=not progress_bar,
        desc="evaluate",
        unit="slot",
    ) as bar:
        for batch_size in batch_sizes:
            core = UAVAoIBatch(config, num_envs=batch_size)
            core.np_random = rng
            batch = _run_batch(policy, core, observation_fn, deterministic, bar)
            for name, values in batch.items():
                parts[name].append(values)
    return EvaluationResult(
        **{name: np.concatenate(values) for name, values in parts.items()},
        seed=int(seed),
        config=config,
    )


def _run_batch(
    policy: PredictsActions | SeesState,
    core: UAVAoIBatch,
    observation_fn: Callable[[UAVAoIBatch], np.ndarray] | None,
    deterministic: bool,
    bar: tqdm,
) -> dict[str, np.ndarray]:
    """One episode of every env in ``core``; per-env metric arrays keyed as ``METRICS``."""
    cfg = core.config
    batch_size, num_uavs, horizon = core.num_envs, cfg.num_uavs, cfg.episode_length
    obs = core.reset()
    aoi_sum = np.zeros(batch_size)
    energy_sum = np.zeros(batch_size)
    collisions = np.zeros(batch_size)
    returns = np.zeros(batch_size)
    served = np.zeros(batch_size)
    state = None
    episode_start = np.ones(batch_size * num_uavs, dtype=bool)
    oracle = sees_state(policy)
    for _ in range(horizon):
        if oracle:
            actions = np.asarray(policy.act_on_state(core))
            if actions.shape != (batch_size, num_uavs, 2):
                raise ValueError(
                    f"policy.act_on_state returned actions of shape {actions.shape}; "
                    f"expected ({batch_size}, {num_uavs}, 2)"
                )
        else:
            if observation_fn is not None:
                obs = _checked_observation(observation_fn(core), batch_size, num_uavs)
            actions, state = policy.predict(
                obs.reshape(batch_size * num_uavs, -1),
                state=state,
                episode_start=episode_start,
                deterministic=deterministic,
            )
            actions = np.asarray(actions)
            if actions.size != batch_size * num_uavs * 2:
                raise ValueError(
                    f"policy.predict returned actions of shape {actions.shape} for "
                    f"{batch_size * num_uavs} observations; expected ({batch_size * num_uavs}, 2)"
                )
        obs, rewards, _, info = core.step(actions.reshape(batch_size, num_uavs, 2))
        aoi_sum += info["aoi_mean"]
        energy_sum += info["energy"].mean(axis=-1)
        collisions += info["collided"].sum(axis=-1)
        returns += rewards
        served += info["served"].sum(axis=-1)
        episode_start = np.zeros_like(episode_start)
        bar.update(1)
    return {
        "mean_aoi": aoi_sum / horizon,
        "mean_energy": energy_sum / horizon,
        "collisions": collisions,
        "episode_return": returns,
        "served": served,
    }


def _checked_observation(obs: np.ndarray, batch_size: int, num_uavs: int) -> np.ndarray:
    obs = np.asarray(obs)
    if obs.ndim != 3 or obs.shape[:2] != (batch_size, num_uavs):
        raise ValueError(
            f"observation_fn must return an array (B, N, d) = ({batch_size}, {num_uavs}, d), "
            f"got shape {obs.shape}"
        )
    return obs


def _check_int(name: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ValueError(f"{name} must be an integer, got {value!r}")
