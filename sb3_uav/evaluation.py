"""Evaluation of any policy with SB3's ``predict`` over held-out layouts.

``evaluate_on_heldout(model_or_policy, config, n_episodes, seed)`` steps all ``n_episodes``
held-out layouts of the scenario ``config`` at once on the batched core
(``sb3_uav.envs.UAVAoIBatch``), so evaluating 100 episodes costs about as much as a few dozen
single-env episodes. Heuristics (``sb3_uav.baselines.heuristics``) and trained SB3 models go through
the same path. Which view a trained model reads is found from its observation space
(``check_model``, ``sb3_uav.policy_views``): the local observation, the joint one (own and
neighbours', CADTC) or the centralized ``(N, d)`` (MADDPG), and its input is that view's
observation, the one its training VecEnv gives, so a CADTC model trained in plain Python
evaluates as it is. An oracle
that sees the whole state (``SeesState``, e.g. the full-information planner
``sb3_uav.baselines.planner.PlannerPolicy``) is handed the core instead of the observations.

Held-out layouts: evaluation draws its layouts from the seed ``EVAL_SEED_OFFSET + seed``
while every training seed must lie in ``[0, EVAL_SEED_OFFSET)`` (``check_training_seed``), so
no evaluation layout comes from a seed any training run used.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np
from gymnasium.utils import seeding
from scipy import stats
from tqdm import tqdm

from sb3_uav.envs.batch import UAVAoIBatch
from sb3_uav.envs.config import UAVAoIConfig
from sb3_uav.envs.target_actions import is_target_action_space, target_velocities
from sb3_uav.envs.uav_aoi.message_channel import MessageChannel
from sb3_uav.envs.validation import check_non_negative_int, check_positive_int
from sb3_uav.policy_views import (
    ModelCheck,
    PredictsActions,
    SeesState,
    check_model,
    observation_shapes,
    sees_state,
)
from sb3_uav.progress import progress

__all__ = [
    "EVAL_SEED_OFFSET",
    "MAX_ENVS_PER_BATCH",
    "METRICS",
    "METRIC_DECIMALS",
    "EvaluationResult",
    "ModelCheck",
    "PredictsActions",
    "SeesState",
    "check_model",
    "check_training_seed",
    "confidence_half_width",
    "evaluate_on_heldout",
    "evaluation_seed",
    "format_mean_ci",
    "format_metric",
    "observation_shapes",
    "sees_state",
]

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

METRIC_DECIMALS: dict[str, int] = {
    "mean_aoi": 3,
    "mean_energy": 3,
    "collisions": 2,
    "episode_return": 1,
    "served": 2,
}
"""Decimals each metric is shown with (tables, training's evaluation lines): fixed per metric,
never scientific notation."""


def format_metric(name: str, value: float) -> str:
    """``value`` of metric ``name`` with its fixed decimals (:data:`METRIC_DECIMALS`)."""
    if math.isnan(value):
        return "n/a"
    return f"{value:.{METRIC_DECIMALS.get(name, 3)}f}"


def format_mean_ci(name: str, stats: dict[str, float]) -> str:
    """``mean ± ci95`` of metric ``name`` (a :meth:`EvaluationResult.summary` entry)."""
    return f"{format_metric(name, stats['mean'])} ± {format_metric(name, stats['ci95'])}"


def check_training_seed(seed: int) -> int:
    """Return ``seed`` if it may seed training, else raise ValueError.

    Training seeds lie in ``[0, EVAL_SEED_OFFSET)``, disjoint from the evaluation seeds.

    :param seed: a training seed.
    """
    is_integer = isinstance(seed, numbers.Integral) and not isinstance(seed, bool | np.bool_)
    if is_integer and not 0 <= seed < EVAL_SEED_OFFSET:
        raise ValueError(
            f"training seed must be in [0, {EVAL_SEED_OFFSET}) so that it stays disjoint from "
            f"the evaluation seeds (>= EVAL_SEED_OFFSET = {EVAL_SEED_OFFSET}), got {seed}"
        )
    return check_non_negative_int(seed, "training seed")


def evaluation_seed(seed: int) -> int:
    """The environment seed of evaluation run ``seed`` (>= 0): ``EVAL_SEED_OFFSET + seed``.

    :param seed: the evaluation run's seed.
    """
    return EVAL_SEED_OFFSET + check_non_negative_int(seed, "evaluation seed")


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

    def to_dict(self, episodes: bool = True) -> dict[str, Any]:
        """A JSON-friendly dict: summary, per-episode values, seed and config (NaN -> None).

        :param episodes: include ``"episodes"``, each metric's per-episode values.
        """
        summary = {
            name: {key: (None if math.isnan(value) else value) for key, value in entry.items()}
            for name, entry in self.summary().items()
        }
        data: dict[str, Any] = {
            "n_episodes": self.n_episodes,
            "seed": self.seed,
            "env_seed": evaluation_seed(self.seed),
            "summary": summary,
        }
        if episodes:
            data["episodes"] = {name: getattr(self, name).tolist() for name in METRICS}
        data["config"] = self.config.to_dict()
        return data


def evaluate_on_heldout(
    model_or_policy: PredictsActions | SeesState,
    config: UAVAoIConfig,
    n_episodes: int = 100,
    seed: int = 0,
    observation_fn: Callable[[UAVAoIBatch], np.ndarray] | None = None,
    trained_config: UAVAoIConfig | None = None,
    progress_bar: bool = False,
    deterministic: bool = True,
    max_envs_per_batch: int = MAX_ENVS_PER_BATCH,
    message_channel: MessageChannel | None = None,
    model_check: ModelCheck | None = None,
) -> EvaluationResult:
    """Run ``n_episodes`` held-out episodes of scenario ``config``; per-episode metrics.

    The policy's input is the observation of the view it reads (its training VecEnv's,
    ``ModelCheck.slot_view``), found by :func:`check_model` from its observation space
    (local, joint or centralized view) unless ``observation_fn`` is given; a model that
    cannot read this scenario raises ValueError before anything runs.

    The episodes are stepped together, at most ``max_envs_per_batch`` at a time, on
    ``UAVAoIBatch`` cores that share one generator seeded with ``EVAL_SEED_OFFSET + seed``
    (so the first batch is exactly ``reset(seed=EVAL_SEED_OFFSET + seed)``). Each slot the
    observations ``(B, N, d)`` are flattened env-copy-major to ``(B * N, d)`` for
    ``policy.predict`` and its actions reshaped back to ``(B, N, 2)``. A policy with
    ``sees_state = True`` (``SeesState``, an oracle) gets ``policy.act_on_state(core)``
    instead and must return ``(B, N, 2)``; ``observation_fn`` and ``deterministic`` are then
    unused.

    :param model_or_policy: a trained SB3 model (or its policy), anything with SB3's
        ``predict`` (a heuristic), or an oracle with ``sees_state = True`` and
        ``act_on_state(core)``.
    :param config: the scenario evaluated.
    :param n_episodes: number of held-out episodes (>= 1).
    :param seed: evaluation seed (>= 0); the same seed gives the same layouts and results.
    :param observation_fn: ``observation_fn(core) -> (B, N, d)`` builds the policy's input
        from the core's state after each reset and step; ``None``: the one of the view the
        model reads (:func:`check_model`).
    :param trained_config: the model's training scenario, if known (only for the checks).
    :param progress_bar: show a tqdm bar over the slots stepped.
    :param deterministic: passed to ``policy.predict``.
    :param max_envs_per_batch: largest batch of episodes stepped at once (>= 1).
    :param message_channel: lost, late or noisy neighbour messages
        (``sb3_uav.envs.uav_aoi.message_channel``) for a policy that reads the joint view
        (CADTC, CADTC-noSC, ``auction-joint``); its drops and noise come from a generator
        seeded with ``EVAL_SEED_OFFSET + seed``, so every policy evaluated with one seed meets
        the same ones. ValueError for a policy of another view (it receives no messages) or
        with ``observation_fn`` (build the channel into it: ``MessageLink.core_observations``).
    :param model_check: ``check_model(model_or_policy, config, trained_config)`` when the
        caller has it (a policy checked once, evaluated on several layout sets); ValueError
        if it is of another scenario.
    """
    policy = model_or_policy
    if not isinstance(config, UAVAoIConfig):
        raise ValueError(f"config must be a UAVAoIConfig, got {type(config).__name__}")
    n_episodes = check_positive_int(n_episodes, "n_episodes")
    max_envs_per_batch = check_positive_int(max_envs_per_batch, "max_envs_per_batch")
    observe = _observer(
        policy, config, trained_config, observation_fn, message_channel, model_check, seed
    )
    rng, _ = seeding.np_random(evaluation_seed(seed))

    full, rest = divmod(int(n_episodes), int(max_envs_per_batch))
    batch_sizes = [max_envs_per_batch] * full + ([rest] if rest else [])
    parts: dict[str, list[np.ndarray]] = {name: [] for name in METRICS}
    with progress(
        total=len(batch_sizes) * config.episode_length,
        disable=not progress_bar,
        desc="evaluate",
        unit="slot",
    ) as bar:
        for batch_size in batch_sizes:
            core = UAVAoIBatch(config, num_envs=batch_size)
            core.np_random = rng
            batch = _run_batch(policy, core, observe, deterministic, bar)
            for name, values in batch.items():
                parts[name].append(values)
    return EvaluationResult(
        **{name: np.concatenate(values) for name, values in parts.items()},
        seed=int(seed),
        config=config,
    )


def _observer(
    policy: Any,
    config: UAVAoIConfig,
    trained_config: UAVAoIConfig | None,
    observation_fn: Callable[[UAVAoIBatch], np.ndarray] | None,
    channel: MessageChannel | None,
    model_check: ModelCheck | None,
    seed: int,
) -> Callable[[UAVAoIBatch, np.ndarray], np.ndarray] | None:
    """``observe(core, local) -> (B, N, d')``, the policy's input each slot (None: an oracle's,
    which reads the core): ``observation_fn``'s, or that of the view the policy reads, with
    ``channel`` on its messages (seeded with the evaluation's env seed)."""
    if observation_fn is not None:
        if channel is not None and not channel.is_perfect:
            raise ValueError(
                "give message_channel or observation_fn, not both: the channel applies to the "
                "joint view; build it into your observation_fn with MessageLink.core_observations"
            )
        return lambda core, local: observation_fn(core)
    if model_check is None:
        model_check = check_model(policy, config, trained_config)
    elif model_check.config != config:
        raise ValueError(
            "model_check is the check of another scenario than config: check the policy "
            "against the scenario evaluated (check_model(policy, config))"
        )
    view = model_check.slot_view(channel, evaluation_seed(seed))
    return None if view is None else view.core_observations


def _run_batch(
    policy: PredictsActions | SeesState,
    core: UAVAoIBatch,
    observe: Callable[[UAVAoIBatch, np.ndarray], np.ndarray] | None,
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
    # A policy of target actions (sb3_uav.vec_env.TargetActions) is flown by its controller.
    space = None if oracle else getattr(policy, "action_space", None)
    speeds = int(space.nvec[1]) if space is not None and is_target_action_space(space, cfg) else 0
    for _ in range(horizon):
        if oracle:
            # sees_state(policy) marks an oracle (SeesState), by a flag mypy cannot narrow on.
            actions = np.asarray(cast(SeesState, policy).act_on_state(core))
            if actions.shape != (batch_size, num_uavs, 2):
                raise ValueError(
                    f"policy.act_on_state returned actions of shape {actions.shape}; "
                    f"expected ({batch_size}, {num_uavs}, 2)"
                )
        else:
            local = obs
            if observe is not None:
                obs = _checked_observation(observe(core, local), batch_size, num_uavs)
            # Not an oracle (see above): a PredictsActions.
            actions, state = cast(PredictsActions, policy).predict(
                obs.reshape(batch_size * num_uavs, -1),
                state=state,
                episode_start=episode_start,
                deterministic=deterministic,
            )
            actions = np.asarray(actions)
            if speeds:
                actions = target_velocities(
                    local, actions.reshape(batch_size, num_uavs, 2), cfg, speeds
                )
            if actions.size != batch_size * num_uavs * 2:
                raise ValueError(
                    f"policy.predict returned actions of shape {actions.shape} for "
                    f"{batch_size * num_uavs} observations; expected ({batch_size * num_uavs}, 2)"
                )
        obs, rewards, _, info = core.step(actions.reshape(batch_size, num_uavs, 2))
        aoi_sum += info["mean_aoi"]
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
