"""Evaluation of any policy with SB3's ``predict`` over held-out layouts.

``evaluate_on_heldout(model_or_policy, config, n_episodes, seed)`` steps all ``n_episodes``
held-out layouts of the scenario ``config`` at once on the batched core
(``sb3_uav.envs.UAVAoIBatch``), so evaluating 100 episodes costs about as much as a few dozen
single-env episodes. Heuristics (``sb3_uav.baselines.heuristics``) and trained SB3 models go through
the same path. A trained model's input is read from its observation space (``check_model``):
the local observation, the joint one (own and neighbours', CADTC) or the centralized
``(N, d)`` (MADDPG), so a CADTC model trained in plain Python evaluates as it is. An oracle
that sees the whole state (``SeesState``, e.g. the full-information planner
``sb3_uav.baselines.planner.PlannerPolicy``) is handed the core instead of the observations.

Held-out layouts: evaluation draws its layouts from the seed ``EVAL_SEED_OFFSET + seed``
while every training seed must lie in ``[0, EVAL_SEED_OFFSET)`` (``check_training_seed``), so
no evaluation layout comes from a seed any training run used.
"""

from __future__ import annotations

import math
import numbers
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol, cast

import numpy as np
from gymnasium.utils import seeding
from scipy import stats
from tqdm import tqdm

from sb3_uav.envs.batch import UAVAoIBatch
from sb3_uav.envs.config import UAVAoIConfig
from sb3_uav.envs.observation import OWN_FEATURES, SENSOR_FEATURES, UAV_FEATURES, ObservationLayout
from sb3_uav.envs.target_actions import is_target_action_space, target_velocities
from sb3_uav.envs.uav_aoi.joint_observation import JointObservationLayout, core_joint_observations
from sb3_uav.envs.uav_aoi.message_channel import MessageChannel, MessageLink
from sb3_uav.envs.validation import check_non_negative_int, check_positive_int
from sb3_uav.progress import progress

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
    full-information planner. ``evaluate_on_heldout`` recognises it by ``sees_state = True`` and
    calls ``act_on_state(core)`` each slot instead of ``predict``; it must not change the core.
    """

    sees_state: bool
    note: str
    """How outputs label its results (an oracle, or what it reads of the state)."""

    def act_on_state(self, core: UAVAoIBatch) -> np.ndarray:
        """Normalised velocities ``(B, N, 2)`` for the core's current state."""
        ...

    def estimated_seconds(self, n_episodes: int, max_batch: int) -> float:
        """Estimated CPU seconds of ``n_episodes`` episodes, ``max_batch`` stepped together."""
        ...


def sees_state(policy: Any) -> bool:
    """Whether ``policy`` is an oracle acting on the core's state (``sees_state = True``).

    :param policy: a policy given to ``evaluate_on_heldout``.
    """
    return getattr(policy, "sees_state", False) is True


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


VIEWS = ("local", "joint", "centralized")
"""What a trained model reads each slot: a UAV's local observation ``(d,)``, its joint one
``(J,)`` (own and its neighbours' local observations and a mask, CADTC's input) or every
UAV's at once ``(N, d)`` (the centralized view of MADDPG/MATD3)."""


@dataclass(frozen=True)
class ModelCheck:
    """How a policy reads a scenario (:func:`check_model`).

    :param view: ``"local"``, ``"joint"``, ``"centralized"`` (see :data:`VIEWS`) or
        ``"state"`` for an oracle (``SeesState``).
    :param observation_fn: builds the policy's input from the core (``None``: the local
        observations), what ``evaluate_on_heldout`` uses.
    :param notes: notices for the reader, e.g. that this is a transfer evaluation (another
        team size or sensor count than the model was trained on).
    """

    view: str
    observation_fn: Callable[[UAVAoIBatch], np.ndarray] | None = None
    notes: tuple[str, ...] = ()


def observation_shapes(config: UAVAoIConfig) -> dict[str, tuple[int, ...]]:
    """The observation shape of each view (:data:`VIEWS`) in scenario ``config``.

    :param config: the scenario.
    """
    local = ObservationLayout.from_config(config).size
    joint = JointObservationLayout(local, config.observed_uavs).size
    return {"local": (local,), "joint": (joint,), "centralized": (config.num_uavs, local)}


def check_model(
    policy: Any, config: UAVAoIConfig, trained_config: UAVAoIConfig | None = None
) -> ModelCheck:
    """Which view ``policy`` reads, from its observation space, and whether it fits ``config``.

    A model with a 2-D observation space ``(N', d)`` reads the centralized view; a 1-D one
    ``(s,)`` reads the local view when ``s`` is the scenario's local size and the joint view
    when it is the joint size (a CADTC policy must be joint). A policy without an observation
    space (a heuristic) reads the local observations; an oracle (``sees_state``) the state.
    A per-agent policy serves any team size and sensor count whose observation size it reads:
    when that differs from the training scenario's (``trained_config``, or ``N'`` for the
    centralized view) the result carries a transfer-evaluation notice.

    Raises ValueError, saying which counts differ, when the observation sizes do not match.

    :param policy: a trained SB3 model or policy, a heuristic, or an oracle.
    :param config: the scenario to evaluate on.
    :param trained_config: the scenario the model was trained on, if known.
    """
    if sees_state(policy):
        return ModelCheck("state")
    shape = getattr(getattr(policy, "observation_space", None), "shape", None)
    if shape is None:
        return ModelCheck("local")
    shape = tuple(int(size) for size in shape)
    state_size = _state_size(policy)
    if state_size:
        # The actor slices the trailing global state off (sb3_uav.global_state), so it reads
        # the view before it; zeros stand in for the state: nothing at execution reads it.
        shape = (shape[0] - state_size,)
    shapes = observation_shapes(config)
    if len(shape) == 2:
        view = "centralized" if shape[1] == shapes["local"][0] else None
    else:
        view = next((name for name in ("local", "joint") if shapes[name] == shape), None)
    cadtc = _is_cadtc(policy)
    if cadtc and view == "local" and shapes["joint"] == shape:
        view = "joint"
    if view is None or (cadtc and view != "joint"):
        raise ValueError(_shape_mismatch(shape, config, trained_config, cadtc))
    trained = _trained_counts(shape, view, trained_config)
    notes: tuple[str, ...] = ()
    if trained is not None and trained != (config.num_uavs, config.num_sensors):
        notes = (
            f"transfer evaluation: the model was trained with N={trained[0]} UAVs"
            + (f", K={trained[1]} sensors" if trained[1] is not None else "")
            + f" and is evaluated with N={config.num_uavs}, K={config.num_sensors} (the same "
            f"observation size, so its policy can act, on a team or sensor count it did not "
            "train on)",
        )
    observation_fn: Callable[[UAVAoIBatch], np.ndarray] | None = (
        core_joint_observations if view == "joint" else None
    )
    if state_size:
        observation_fn = _without_state(observation_fn, state_size)
    return ModelCheck(view, observation_fn, notes)


def _state_size(policy: Any) -> int:
    """The length of the global state that ends each of ``policy``'s observations (a critic
    that sees the state, ``critic_observation="state"``), 0 for every other policy."""
    return int(getattr(getattr(policy, "policy", policy), "state_size", 0))


def _without_state(
    observation_fn: Callable[[UAVAoIBatch], np.ndarray] | None, state_size: int
) -> Callable[[UAVAoIBatch], np.ndarray]:
    """``observation_fn`` (None: the local observations) followed by ``state_size`` zeros."""

    def observe(core: UAVAoIBatch) -> np.ndarray:
        observations = core.observe() if observation_fn is None else observation_fn(core)
        padding = np.zeros((*observations.shape[:-1], state_size), dtype=observations.dtype)
        return np.concatenate([observations, padding], axis=-1)

    return observe


def _is_cadtc(policy: Any) -> bool:
    # Looked up, not imported: a CADTC model exists only once its module (and torch) is loaded.
    module = sys.modules.get("sb3_uav.cadtc.policies")
    if module is None:
        return False
    return isinstance(getattr(policy, "policy", policy), module.CADTCPolicy)


def _trained_counts(
    shape: tuple[int, ...], view: str, trained_config: UAVAoIConfig | None
) -> tuple[int, int | None] | None:
    """``(N, K)`` of the training scenario, as far as it is known (K: None if unknown)."""
    if trained_config is not None:
        return trained_config.num_uavs, trained_config.num_sensors
    if view == "centralized":
        return shape[0], None
    return None


def _shape_mismatch(
    shape: tuple[int, ...],
    config: UAVAoIConfig,
    trained_config: UAVAoIConfig | None,
    cadtc: bool,
) -> str:
    shapes = observation_shapes(config)
    if len(shape) == 2:
        expected = f"centralized {shapes['centralized']}"
    elif cadtc:
        expected = f"joint {shapes['joint']} (a CADTC policy reads the joint view)"
    else:
        expected = f"local {shapes['local']} or joint {shapes['joint']}"
    message = (
        f"the model reads observations of shape {shape} but the scenario (observed_sensors="
        f"{config.observed_sensors}, observed_uavs={config.observed_uavs}) gives {expected}"
    )
    if trained_config is not None:
        changed = [
            f"{name}={getattr(trained_config, name)} (here {getattr(config, name)})"
            for name in ("observed_sensors", "observed_uavs")
            if getattr(trained_config, name) != getattr(config, name)
        ]
        if changed:
            return f"{message}; it was trained with {', '.join(changed)}: evaluate it with those"
        return (
            f"{message}; its recorded training scenario gives the same: the zip does not match it"
        )
    fitting = _fitting_counts(shape, config.observed_uavs)
    if fitting:
        return f"{message}; its size fits {fitting}: set those (--set FIELD=VALUE)"
    return message


def _fitting_counts(shape: tuple[int, ...], observed_uavs: int) -> str | None:
    """The observed_sensors that gives an observation of ``shape`` with ``observed_uavs``."""
    size, neighbours = shape[-1], observed_uavs
    views = [("local", size)]
    if len(shape) == 1 and (size - neighbours) % (neighbours + 1) == 0:
        views.append(("joint", (size - neighbours) // (neighbours + 1)))
    for view, local in views:
        sensors, rest = divmod(local - OWN_FEATURES - UAV_FEATURES * neighbours, SENSOR_FEATURES)
        if sensors >= 1 and rest == 0:
            name = "centralized" if len(shape) == 2 else view
            return f"observed_sensors={sensors} with observed_uavs={neighbours} ({name} view)"
    return None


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
) -> EvaluationResult:
    """Run ``n_episodes`` held-out episodes of scenario ``config``; per-episode metrics.

    The policy's input is found by :func:`check_model` from its observation space (local,
    joint or centralized view) unless ``observation_fn`` is given; a model that cannot read
    this scenario raises ValueError before anything runs.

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
    """
    policy = model_or_policy
    if not isinstance(config, UAVAoIConfig):
        raise ValueError(f"config must be a UAVAoIConfig, got {type(config).__name__}")
    n_episodes = check_positive_int(n_episodes, "n_episodes")
    max_envs_per_batch = check_positive_int(max_envs_per_batch, "max_envs_per_batch")
    if message_channel is not None and not message_channel.is_perfect:
        observation_fn = _channel_observations(
            policy, config, trained_config, message_channel, observation_fn, seed
        )
    elif observation_fn is None:
        observation_fn = check_model(policy, config, trained_config).observation_fn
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
            batch = _run_batch(policy, core, observation_fn, deterministic, bar)
            for name, values in batch.items():
                parts[name].append(values)
    return EvaluationResult(
        **{name: np.concatenate(values) for name, values in parts.items()},
        seed=int(seed),
        config=config,
    )


def _channel_observations(
    policy: Any,
    config: UAVAoIConfig,
    trained_config: UAVAoIConfig | None,
    channel: MessageChannel,
    observation_fn: Callable[[UAVAoIBatch], np.ndarray] | None,
    seed: int,
) -> Callable[[UAVAoIBatch], np.ndarray]:
    """The joint observations through ``channel``, for a policy that reads the joint view."""
    if observation_fn is not None:
        raise ValueError(
            "give message_channel or observation_fn, not both: the channel applies to the "
            "joint view; build it into your observation_fn with MessageLink.core_observations"
        )
    view = check_model(policy, config, trained_config).view
    if view != "joint":
        raise ValueError(
            f"a message channel applies to policies that read the joint view (CADTC, "
            f"CADTC-noSC, auction-joint); this one reads the {view} view and receives no "
            "messages: evaluate it without message_channel"
        )
    local_low, local_high = ObservationLayout.from_config(config).bounds()
    layout = JointObservationLayout(local_low.size, config.observed_uavs)
    link = MessageLink(channel, layout, local_low, local_high, seed=evaluation_seed(seed))
    state_size = _state_size(policy)
    if state_size:
        return _without_state(link.core_observations, state_size)
    return link.core_observations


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
            if observation_fn is not None:
                obs = _checked_observation(observation_fn(core), batch_size, num_uavs)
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
