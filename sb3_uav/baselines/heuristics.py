"""Baselines that need no learning: random, greedy and auction-based trajectory control.

Every policy decides from the UAVs' *local* observations only (layout in
``sb3_uav.envs.observation``) and exposes Stable-Baselines3's ``predict`` signature, so one
evaluation path (``sb3_uav.evaluation.evaluate_on_heldout``) serves heuristics and trained models
alike. ``predict`` takes either one UAV's observation ``(obs_dim,)`` or a batch
``(n_slots, obs_dim)`` ordered env-copy-major, exactly what a model trained on the
parameter-sharing VecEnv receives: rows ``[copy 0: uav 0 .. uav N-1, copy 1: uav 0, ...]``.
A single environment is the batch ``(N, obs_dim)``.

``HEURISTICS`` also registers ``"planner"``, the full-information planner
(``sb3_uav.baselines.planner.PlannerPolicy``). It is an **oracle, not a deployable policy**: it
sees the
whole state of the core (every position, AoI and remaining bits), so it has no ``predict``;
``evaluate_on_heldout`` hands it the core instead (``sees_state = True``). It is a reference that
turns the other results into optimality gaps.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
from gymnasium import spaces

from sb3_uav.envs.config import UAVAoIConfig
from sb3_uav.envs.observation import SENSOR_FEATURES, ObservationLayout
from sb3_uav.envs.uav_aoi.joint_observation import JointObservationLayout

if TYPE_CHECKING:
    from sb3_uav.baselines.local_planner import LocalPlannerPolicy
    from sb3_uav.baselines.planner import PlannerPolicy

# Features of one observed-SN block of the observation (see sb3_uav.envs.observation's layout).
_SENSOR_OFFSET = slice(0, 2)
_SENSOR_AOI = 2
_SENSOR_VALID = 3

# Targets closer than this (metres) count as reached: the UAV hovers instead of flying a
# direction that float32 rounding makes meaningless.
ARRIVAL_TOLERANCE_M = 1e-3


class HeuristicPolicy(ABC):
    """Base of the non-learning policies: input checks and SB3's ``predict`` signature.

    :param config: the scenario the observations come from; ``None`` uses the defaults.
    """

    def __init__(self, config: UAVAoIConfig | None = None) -> None:
        self.config = config if config is not None else UAVAoIConfig()
        if not isinstance(self.config, UAVAoIConfig):
            raise ValueError(f"config must be a UAVAoIConfig, got {type(self.config).__name__}")
        self.layout = ObservationLayout.from_config(self.config)

    @property
    def input_size(self) -> int:
        """Size of one UAV's input: its local observation (``layout.size``)."""
        return self.layout.size

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, None]:
        """Actions for the given observations, as ``model.predict`` in Stable-Baselines3.

        :param observation: ``(obs_dim,)`` for one UAV or ``(n_slots, obs_dim)``.
        :param state: ignored (the heuristics are memoryless); kept for SB3 compatibility.
        :param episode_start: ignored, as ``state``.
        :param deterministic: ignored; only ``RandomPolicy`` is stochastic, and always.
        :return: ``(actions, None)``: float32 normalised velocities ``(2,)`` or
            ``(n_slots, 2)``, inside the unit disc.
        """
        obs = np.asarray(observation, dtype=np.float64)
        single = obs.ndim == 1
        if single:
            obs = obs[None, :]
        if obs.ndim != 2 or obs.shape[1] != self.input_size:
            raise ValueError(
                f"observation must have shape ({self.input_size},) or (n_slots, "
                f"{self.input_size}) for this config, got {np.shape(observation)}"
            )
        actions = self._act(obs).astype(np.float32)
        return (actions[0] if single else actions), None

    @abstractmethod
    def _act(self, obs: np.ndarray) -> np.ndarray:
        """Actions ``(n_slots, 2)`` for observations ``(n_slots, obs_dim)``."""

    def _sensor_blocks(self, obs: np.ndarray) -> np.ndarray:
        """The observed-SN features ``(..., observed_sensors, SENSOR_FEATURES)``."""
        sensors = obs[..., self.layout.sensors_slice]
        return sensors.reshape(*obs.shape[:-1], self.layout.observed_sensors, SENSOR_FEATURES)

    def _head_to(self, offset: np.ndarray, has_target: np.ndarray) -> np.ndarray:
        """Full-speed unit headings toward ``offset`` (normalised by the area size).

        ``(..., 2)`` offsets, ``(...)`` booleans; a UAV without a target, or already within
        ``ARRIVAL_TOLERANCE_M`` of it, hovers (zero action).
        """
        norm = np.linalg.norm(offset, axis=-1, keepdims=True)
        move = has_target[..., None] & (norm * self.config.area_size_m > ARRIVAL_TOLERANCE_M)
        return np.where(move, offset / np.where(move, norm, 1.0), 0.0)


class RandomPolicy(HeuristicPolicy):
    """Each UAV draws its normalised velocity uniformly in ``[-1, 1]^2`` every slot.

    This is ``action_space.sample()`` of every agent (the env projects draws outside the unit
    disc onto it). It is random even with ``deterministic=True``.

    :param config: the scenario; ``None`` uses the defaults.
    :param seed: seed of the policy's own generator (independent of the env's).
    """

    def __init__(self, config: UAVAoIConfig | None = None, seed: int | None = None) -> None:
        super().__init__(config)
        self.rng = np.random.default_rng(seed)

    def _act(self, obs: np.ndarray) -> np.ndarray:
        return self.rng.uniform(-1.0, 1.0, (obs.shape[0], 2))


class GreedyPolicy(HeuristicPolicy):
    """The paper's greedy baseline: each UAV flies at full speed toward its nearest SN.

    The nearest SN is the first observed-SN slot (slots are sorted by distance). The action is
    the unit vector toward it; a UAV already within ``ARRIVAL_TOLERANCE_M`` of it hovers.
    UAVs do not coordinate, so several may chase the same SN, and at full speed a UAV
    overshoots an SN closer than one slot of flight and oscillates around it.

    :param config: the scenario; ``None`` uses the defaults.
    """

    def _act(self, obs: np.ndarray) -> np.ndarray:
        nearest = self._sensor_blocks(obs)[:, 0]
        return self._head_to(nearest[:, _SENSOR_OFFSET], nearest[:, _SENSOR_VALID] > 0.5)


class AuctionPolicy(HeuristicPolicy):
    """Auction-based assignment of SNs to UAVs (the paper's baseline after its ref. [17]).

    Each step, in every env copy independently, every UAV bids for each SN it observes with
    the utility

    ``u(n, k) = aoi_k / (T + 1) - distance_weight * ||c_k - c_n|| / area_size_m``,

    the observation's normalised AoI (in (0, 1]) minus the weighted normalised horizontal
    distance (in [0, sqrt 2]): stale SNs are worth more, far ones less. One slot of AoI is
    worth ``1 / (T + 1)``; with the default weight 0.1 it balances ``area_size_m / (0.1 (T+1))``
    metres, about 77 m (two slots of flight) at the paper's values.

    A greedy sequential auction assigns the SNs: the highest remaining bid wins, its UAV and
    its SN leave the auction, and so on until no UAV has an unclaimed SN to bid on (at most N
    rounds). Each SN is thus won by at most one UAV and each UAV wins at most one SN; ties go
    to the lowest UAV index, then to its nearer SN. Each winner flies at full speed toward its
    SN (hovering once within ``ARRIVAL_TOLERANCE_M``). A UAV that wins nothing could only
    head to an SN won by another UAV, as the auction ran until it had no unclaimed SN left,
    so it hovers, which also saves energy, until a later auction gives it one. The auction is
    rerun every step, so assignments follow the changing AoI.

    An SN seen by several UAVs is recognised by its absolute position, rebuilt as the UAV's
    own position plus the observed offset; two reconstructions within ``match_tolerance``
    (normalised units, covering float32 rounding) are the same SN.

    :param config: the scenario; ``None`` uses the defaults.
    :param distance_weight: weight of the normalised distance in the bid (>= 0).
    :param match_tolerance: largest per-axis gap, over the area size, between two
        reconstructions of one SN (> 0).
    """

    def __init__(
        self,
        config: UAVAoIConfig | None = None,
        distance_weight: float = 0.1,
        match_tolerance: float = 1e-5,
    ) -> None:
        super().__init__(config)
        if not np.isfinite(distance_weight) or distance_weight < 0:
            raise ValueError(f"distance_weight must be a finite number >= 0, got {distance_weight}")
        if not np.isfinite(match_tolerance) or match_tolerance <= 0:
            raise ValueError(f"match_tolerance must be a finite number > 0, got {match_tolerance}")
        self.distance_weight = float(distance_weight)
        self.match_tolerance = float(match_tolerance)

    def _act(self, obs: np.ndarray) -> np.ndarray:
        num_uavs = self.config.num_uavs
        if obs.shape[0] == 1:
            # One UAV's observation on its own: it is the only bidder.
            num_uavs = 1
        elif obs.shape[0] % num_uavs:
            raise ValueError(
                f"AuctionPolicy needs whole env copies: n_slots = {obs.shape[0]} is not a "
                f"multiple of num_uavs = {num_uavs}"
            )
        obs = obs.reshape(-1, num_uavs, obs.shape[-1])
        targets, has_target = self.assign(obs)
        return self._head_to(targets, has_target).reshape(-1, 2)

    def assign(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Run the auction on ``(B, N, obs_dim)`` observations.

        :return: ``(offsets (B, N, 2), won (B, N))``: each UAV's offset to the SN it won
            (normalised by the area size; zero where it won nothing).
        """
        batch_size, num_uavs, _ = obs.shape
        observed = self.layout.observed_sensors
        sensors = self._sensor_blocks(obs).reshape(batch_size, num_uavs * observed, -1)
        offsets = sensors[..., _SENSOR_OFFSET]
        valid = sensors[..., _SENSOR_VALID] > 0.5
        bidder = np.repeat(np.arange(num_uavs), observed)
        own = obs[..., self.layout.own_slice]
        absolute = own[:, bidder] + offsets
        bids = sensors[..., _SENSOR_AOI] - self.distance_weight * np.linalg.norm(offsets, axis=-1)
        sensor_id = self._identify(absolute, valid)

        open_bid = valid.copy()
        won = np.full((batch_size, num_uavs), -1)
        rows = np.arange(batch_size)
        for _ in range(num_uavs):
            best = np.argmax(np.where(open_bid, bids, -np.inf), axis=-1)
            live = open_bid[rows, best]
            if not live.any():
                break
            envs, best = rows[live], best[live]
            winner = bidder[best]
            won[envs, winner] = best
            open_bid[envs] &= (bidder[None, :] != winner[:, None]) & (
                sensor_id[envs] != sensor_id[envs, best][:, None]
            )
        has_target = won >= 0
        target = np.take_along_axis(offsets, np.maximum(won, 0)[..., None], axis=1)
        return np.where(has_target[..., None], target, 0.0), has_target

    def _identify(self, absolute: np.ndarray, valid: np.ndarray) -> np.ndarray:
        """An id ``(B, S)`` per bid slot: the first slot holding the same SN (-1 if invalid)."""
        gap = np.abs(absolute[:, :, None, :] - absolute[:, None, :, :]).max(axis=-1)
        same = (gap <= self.match_tolerance) & valid[:, :, None] & valid[:, None, :]
        return np.where(valid, np.argmax(same, axis=-1), -1)


class LocalAuctionPolicy(HeuristicPolicy):
    """The auction of :class:`AuctionPolicy` run by every UAV alone, on its local observation.

    No messages: each UAV is the only bidder for the SNs it observes, so it heads to the one
    with the highest bid (stale and near), without knowing which SNs other UAVs take. It is
    :class:`JointAuctionPolicy` (below) with every neighbour message lost, on exactly the
    information a DDPG or TD3 actor reads, so it is the ``sb3_uav.imitation`` teacher for
    those learners.

    :param config: the scenario; ``None`` uses the defaults.
    :param distance_weight: weight of the normalised distance in the bid (>= 0), as in
        ``AuctionPolicy``.
    """

    def __init__(self, config: UAVAoIConfig | None = None, distance_weight: float = 0.1) -> None:
        super().__init__(config)
        self.auction = AuctionPolicy(self.config, distance_weight=distance_weight)

    def _act(self, obs: np.ndarray) -> np.ndarray:
        targets, won = self.auction.assign(obs[:, None, :])
        return self._head_to(targets[:, 0], won[:, 0])


class JointAuctionPolicy(LocalAuctionPolicy):
    """The auction of :class:`AuctionPolicy` run by every UAV on its own, on what it knows
    after CADTC's message exchange: its *joint* observation (its local observation and those
    of its ``observed_uavs`` nearest neighbours, ``sb3_uav.envs.uav_aoi.joint_observation``).

    ``AuctionPolicy`` pools the local observations of all N UAVs of an env copy, as a central
    auctioneer would; here each UAV runs the auction among itself and its neighbours only,
    over the SNs they observe, and follows what it wins. It is the fully decentralized
    counterpart, with exactly the information a CADTC actor reads, so it is the teacher
    of ``sb3_uav.imitation`` for CADTC. Its ``observation_space`` is the joint view's, so
    ``evaluate_on_heldout`` feeds it joint observations.

    :param config: the scenario; ``None`` uses the defaults.
    :param distance_weight: as in :class:`LocalAuctionPolicy`.
    """

    def __init__(self, config: UAVAoIConfig | None = None, distance_weight: float = 0.1) -> None:
        super().__init__(config, distance_weight=distance_weight)
        self.joint_layout = JointObservationLayout(self.layout.size, self.config.observed_uavs)
        low, high = self.joint_layout.bounds(*self.layout.bounds())
        self.observation_space = spaces.Box(low, high, dtype=np.float32)

    @property
    def input_size(self) -> int:
        """Size of one UAV's joint observation."""
        return self.joint_layout.size

    def _act(self, obs: np.ndarray) -> np.ndarray:
        layout = self.joint_layout
        blocks = obs[:, : layout.mask_slice.start].reshape(len(obs), -1, self.layout.size)
        # A missing neighbour's block is zeros already (no valid SN, so no bid); the mask
        # is applied anyway so that the rule depends on nothing but what the mask admits.
        present = np.concatenate([np.ones((len(obs), 1)), obs[:, layout.mask_slice]], axis=1)
        targets, won = self.auction.assign(blocks * (present[..., None] > 0.5))
        return self._head_to(targets[:, 0], won[:, 0])


def _planner(config: UAVAoIConfig, seed: int | None) -> PlannerPolicy:
    # Imported here: the planner needs scipy, which building the CLI's parser does not.
    from sb3_uav.baselines.planner import PlannerPolicy

    return PlannerPolicy(config)


def _local_planner(config: UAVAoIConfig, seed: int | None) -> LocalPlannerPolicy:
    from sb3_uav.baselines.local_planner import LocalPlannerPolicy

    return LocalPlannerPolicy(config)


def _local_planner_with_bits(config: UAVAoIConfig, seed: int | None) -> LocalPlannerPolicy:
    from sb3_uav.baselines.local_planner import LocalPlannerPolicy

    return LocalPlannerPolicy(config, observes_bits=True)


HEURISTICS: dict[
    str, Callable[[UAVAoIConfig, int | None], HeuristicPolicy | PlannerPolicy | LocalPlannerPolicy]
] = {
    "random": lambda config, seed: RandomPolicy(config, seed=seed),
    "greedy": lambda config, seed: GreedyPolicy(config),
    "auction": lambda config, seed: AuctionPolicy(config),
    "auction-joint": lambda config, seed: JointAuctionPolicy(config),
    "auction-local": lambda config, seed: LocalAuctionPolicy(config),
    "planner": _planner,
    "planner-local": _local_planner,
    "planner-local-bits": _local_planner_with_bits,
}
"""Baselines by name. ``"planner"`` is an oracle that sees the whole state, not a
deployable policy (see the module docstring); ``"planner-local"`` plans each UAV on its own
joint observation (``sb3_uav.baselines.local_planner``); ``"planner-local-bits"`` is its diagnostic
that
also knows its SNs' remaining bits, which no observation carries."""


def make_heuristic(
    name: str, config: UAVAoIConfig | None = None, seed: int | None = None
) -> HeuristicPolicy | PlannerPolicy | LocalPlannerPolicy:
    """Build a baseline by name (``"random"``, ``"greedy"``, ``"auction"``, ``"auction-joint"``,
    ``"auction-local"``, ``"planner"`` or ``"planner-local"``).

    ``"planner"`` is the full-information oracle (``sb3_uav.baselines.planner.PlannerPolicy``),
    which
    sees the whole state and is not a deployable policy.

    :param name: one of ``HEURISTICS``.
    :param config: the scenario; ``None`` uses the defaults.
    :param seed: seed of a stochastic policy (only ``random`` uses it).
    """
    if name not in HEURISTICS:
        raise ValueError(f"unknown heuristic policy {name!r}; choose from {sorted(HEURISTICS)}")
    return HEURISTICS[name](config if config is not None else UAVAoIConfig(), seed)
