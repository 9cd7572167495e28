"""A decentralized planner: each UAV plans on what its own observation and messages carry.

``LocalPlannerPolicy`` (``sb3-uav evaluate --policy planner-local``) answers one question:
how well can a team do with *CADTC's information* and the full planner's lookahead? Its gap to
the full-information planner (``sb3_uav.baselines.planner.PlannerPolicy``) is the price of the
information, and a learner's gap to it is the price of the learning.

**What UAV n knows**, each slot, and nothing else: exactly the entries of its joint observation
(``sb3_uav.envs.uav_aoi.joint_observation``, CADTC's actor input), that is

- its own position;
- its ``observed_uavs`` nearest other UAVs, with their positions (their messages carry them);
- the ``observed_sensors`` nearest SNs of itself and of each of those neighbours (its own
  observation and its neighbours' messages): their positions and AoI. An SN seen by several
  of them is one SN (recognised by its position, as ``AuctionPolicy`` does);
- the SN it chose as its own target in the last slot (its own memory).

**What it assumes about the rest.**

- An SN it has not seen is unknown to it: it neither plans for it nor counts its AoI.
- A UAV it has not seen is absent from its world, so it cannot foresee a collision with it.
- It does not observe remaining bits, so every SN it knows holds a full packet of
  ``data_size_bits``.
- Messages are perfect and current (the planner is an upper reference for CADTC's
  information, not a model of a lossy channel).
- There is no wind, as in the full planner's rollouts.

**How it plans.** UAV n builds its *local world* from that knowledge: itself and its
neighbours (``1 + min(observed_uavs, N - 1)`` UAVs), the distinct SNs they see (at most
``min((1 + observed_uavs) observed_sensors, K)``, padded with unknown ones the planner never
targets). In that world it runs the planner's own machinery
(:meth:`sb3_uav.baselines.planner.PlannerPolicy.plan`: coordinate-wise rollouts of the rest of the
episode, a full-information auction for the UAVs without targets), itself first, then its
neighbours (it predicts what they will do), starting from the SN it was flying to if that
upload has not completed. It then flies toward its own target only. The rollout's reward is
the share of the team reward that its world accounts for: ``lambda / K`` per known SN's AoI
(the team's weight, K being the whole team's count), each known UAV's energy share and
collisions. Every UAV plans on its own; two UAVs may pick the same SN.

The local worlds of all UAVs of all layouts are one batch, so a slot costs
``1 + min(observed_uavs, N - 1)`` vectorised rollouts over ``B N (K_l + 1)`` copies of a
local world: the full planner's cost model (:data:`sb3_uav.baselines.planner.PLANNER_COST`) at the
local
world's size and ``N`` times the episodes (:meth:`LocalPlannerPolicy.estimated_seconds`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from sb3_uav.baselines.planner import FREE, HOVER, PlannerPolicy, planner_seconds
from sb3_uav.envs import physics
from sb3_uav.envs.batch import UAVAoIBatch
from sb3_uav.envs.config import UAVAoIConfig
from sb3_uav.envs.observation import nearest_indices, nearest_other_uavs

LOCAL_NOTE = "decentralized: each UAV plans on its own joint observation"
"""How outputs label the local planner's results."""

BITS_NOTE = "decentralized: each UAV plans on its joint observation and its SNs' remaining bits"
"""How outputs label the diagnostic that also knows the remaining bits (``observes_bits``)."""

UNKNOWN_SENSOR_M = -1.0e9
"""Where a local world puts the padding SNs its UAV does not know of: so far outside the area
that none is ever within an SN's radius, and recognised by it (``x <= UNKNOWN_SENSOR_M / 2``)."""


class _LocalWorldPlanner(PlannerPolicy):
    """:class:`PlannerPolicy` on a local world: padding SNs are never targets nor counted, and
    the reward weighs the world's part of the team as the team's reward does.

    :param world_config: the local world's scenario (its UAV and SN counts).
    :param team_config: the whole team's scenario.
    """

    def __init__(
        self,
        world_config: UAVAoIConfig,
        team_config: UAVAoIConfig,
        distance_weight: float,
        approach_m: float,
        sweeps: int,
    ) -> None:
        super().__init__(world_config, distance_weight, approach_m, sweeps)
        # mean over the world's K_l SNs of (AoI * K_l / K) is the team's sum over them / K.
        self._aoi_scale = world_config.num_sensors / team_config.num_sensors
        # A mean energy weighting divides by the team's N, not by the world's.
        self._energy_scale = (
            world_config.num_uavs / team_config.num_uavs
            if team_config.energy_over_uavs == "mean"
            else 1.0
        )

    def _unknown_sensors(self, sensor_positions_m: np.ndarray) -> np.ndarray:
        return sensor_positions_m[..., 0] <= UNKNOWN_SENSOR_M / 2

    def _team_reward(
        self,
        sensor_positions_m: np.ndarray,
        aoi_slots: np.ndarray,
        energy: np.ndarray,
        collided: np.ndarray,
    ) -> np.ndarray:
        known_aoi = np.where(self._unknown_sensors(sensor_positions_m), 0.0, aoi_slots)
        cfg = self.config
        return physics.team_reward(
            known_aoi * self._aoi_scale,
            energy * self._energy_scale,
            collided,
            cfg.aoi_weight,
            cfg.collision_penalty,
        )


UNSEEN_SENSORS = ("spread", "absent")
"""What a UAV assumes about the SNs it has not seen (``LocalPlannerPolicy(unseen_sensors=...)``)."""

GRID_CELLS = 10
"""The ``spread`` prior places unseen SNs at the centres of a ``GRID_CELLS x GRID_CELLS`` grid
over the area."""


class LocalPlannerPolicy:
    """Every UAV plans on its own information: its joint observation (see the module docstring).

    A deployable policy in what it reads: each UAV's decision depends only on the entries of
    its own joint observation, the scenario's constants (area, K, T, the slot) and its own
    last choice. It is evaluated through the core (``sees_state = True``) only because it reads
    those entries from the core's arrays at float64, with the observation's own selection of
    nearest SNs and UAVs (:func:`sb3_uav.envs.observation.nearest_indices`), rather than
    decoding the float32 observation.

    **Unseen SNs.** ``"absent"``: a UAV plans as if the SNs it knows were all there are. Then
    UAVs whose worlds see the same few SNs gather around them and hover there, blind to the
    stale SNs elsewhere (measured: about 20 colliding UAV-slots an episode at 2 observed
    SNs). ``"spread"`` (the default): it knows the team has K SNs in the area, and that none
    it has not seen lies nearer to a member of its world than that member's farthest observed
    SN (the observation holds the nearest ones). So it puts the ``K - known`` unseen ones on
    the centres of a ``GRID_CELLS x GRID_CELLS`` grid outside those discs, spread from near to
    far (at evenly spaced ranks of their distance to itself), each with the AoI of an SN not
    served since the episode began (the slot + 1, its largest possible value).

    :param config: the scenario; ``None`` uses the defaults. Its ``observed_sensors`` and
        ``observed_uavs`` are what each UAV knows.
    :param distance_weight: as :class:`sb3_uav.baselines.planner.PlannerPolicy`'s.
    :param approach_m: as :class:`sb3_uav.baselines.planner.PlannerPolicy`'s.
    :param sweeps: as :class:`sb3_uav.baselines.planner.PlannerPolicy`'s.
    :param unseen_sensors: what it assumes about the SNs it has not seen, one of
        :data:`UNSEEN_SENSORS` (above).
    :param observes_bits: a diagnostic beyond CADTC's information: each UAV also knows the
        remaining bits of the SNs it knows (the core's), instead of assuming full packets.
        It measures what the observation's lack of them costs.
    """

    sees_state = True
    """``evaluate_on_heldout`` calls ``act_on_state(core)``; the policy reads only each UAV's
    joint-observation entries from it."""

    note = LOCAL_NOTE

    def __init__(
        self,
        config: UAVAoIConfig | None = None,
        distance_weight: float = 0.1,
        approach_m: float = 0.0,
        sweeps: int = 1,
        unseen_sensors: str = "spread",
        observes_bits: bool = False,
    ) -> None:
        self.config = config if config is not None else UAVAoIConfig()
        if not isinstance(self.config, UAVAoIConfig):
            raise ValueError(f"config must be a UAVAoIConfig, got {type(self.config).__name__}")
        if unseen_sensors not in UNSEEN_SENSORS:
            raise ValueError(
                f"unseen_sensors must be one of {list(UNSEEN_SENSORS)}, got {unseen_sensors!r}"
            )
        cfg = self.config
        self.unseen_sensors = unseen_sensors
        self.observes_bits = bool(observes_bits)
        self.note = BITS_NOTE if self.observes_bits else LOCAL_NOTE
        self.num_neighbours = min(cfg.observed_uavs, cfg.num_uavs - 1)
        self.observed_sensors = min(cfg.observed_sensors, cfg.num_sensors)
        world_uavs = 1 + self.num_neighbours
        self.known_slots = min(world_uavs * self.observed_sensors, cfg.num_sensors)
        world_sensors = cfg.num_sensors if unseen_sensors == "spread" else self.known_slots
        self.world_config = dataclasses.replace(
            cfg,
            num_uavs=world_uavs,
            num_sensors=world_sensors,
            observed_sensors=min(cfg.observed_sensors, world_sensors),
            observed_uavs=self.num_neighbours,
        )
        self.planner = _LocalWorldPlanner(
            self.world_config, cfg, distance_weight, approach_m, sweeps
        )
        cell = cfg.area_size_m / GRID_CELLS
        centres = (np.arange(GRID_CELLS) + 0.5) * cell
        self.grid_m = np.stack(np.meshgrid(centres, centres, indexing="ij"), -1).reshape(-1, 2)
        # Each UAV's own target of the last call (an SN index of the layout, -1 for none),
        # with the slot it was chosen in.
        self._last: tuple[int, np.ndarray] | None = None

    def estimated_seconds(self, n_episodes: int, max_batch: int) -> float:
        """Estimated CPU seconds of ``n_episodes`` episodes stepped ``max_batch`` at a time:
        the planner's fitted cost (:func:`sb3_uav.baselines.planner.planner_seconds`) at the local
        world's size, each episode's N local worlds planned as one batch."""
        team = self.config.num_uavs
        return planner_seconds(self.world_config, n_episodes * team, max_batch * team)

    def local_worlds(self, core: UAVAoIBatch) -> tuple[np.ndarray, ...]:
        """Each UAV's local world from its joint observation's entries.

        :return: ``(members (B, N, N_l), sensor_ids (B, N, K_s), known (B, N, K_s),
            seen_radius_m (B, N))``: UAV n's world holds UAV n and its neighbours, by
            increasing index; ``sensor_ids`` are the layout's indices of the SNs it knows, in
            increasing order, padded (where ``known`` is False) after them; ``seen_radius_m``
            is each UAV's distance to its farthest observed SN.
        """
        cfg = self.config
        positions = core.uav_positions_m
        batch, num_uavs, _ = positions.shape
        neighbours, _ = nearest_other_uavs(positions, self.num_neighbours)
        own = np.broadcast_to(np.arange(num_uavs)[None, :, None], (batch, num_uavs, 1))
        # In the team's order (the auction's tie order too): UAVs whose worlds hold the same
        # UAVs then plan them in the same order, so they agree on who takes which SN.
        members = np.sort(np.concatenate([own, neighbours], axis=-1), axis=-1)
        rows = np.arange(batch)[:, None, None]
        distance_m = physics.pairwise_distance_m(positions, core.sensor_positions_m)
        seen = nearest_indices(distance_m, self.observed_sensors)
        seen_radius_m = np.take_along_axis(distance_m, seen[..., -1:], axis=-1)[..., 0]
        # The SNs every member of UAV n's world observes, then each one once.
        pooled = seen[rows, members].reshape(batch, num_uavs, -1)
        ordered = np.sort(pooled, axis=-1)
        repeated = np.zeros(ordered.shape, dtype=bool)
        repeated[..., 1:] = ordered[..., 1:] == ordered[..., :-1]
        distinct = np.sort(np.where(repeated, cfg.num_sensors, ordered), axis=-1)
        sensor_ids = distinct[..., : self.known_slots]
        known = sensor_ids < cfg.num_sensors
        return members, np.where(known, sensor_ids, 0), known, seen_radius_m

    def _serving(
        self, uavs: np.ndarray, sensors: np.ndarray, known: np.ndarray, aoi: np.ndarray
    ) -> np.ndarray:
        """Initial targets ``(B, N, N_l)`` of each world's UAVs: the known SN a UAV is within
        an SN's radius of, nearest first, while its upload has not completed (AoI above 1),
        as that UAV is then seen to be serving it; ``FREE`` otherwise."""
        distance_m = physics.pairwise_distance_m(uavs, sensors)
        distance_m = np.where((known & (aoi > 1))[..., None, :], distance_m, np.inf)
        nearest = np.argmin(distance_m, axis=-1)
        within = np.take_along_axis(distance_m, nearest[..., None], axis=-1)[..., 0]
        return np.where(within <= self.config.comm_radius_m, nearest, FREE)

    def act_on_state(self, core: UAVAoIBatch) -> np.ndarray:
        """Normalised velocities ``(B, N, 2)``: each UAV toward its own plan's target.

        :param core: a ``UAVAoIBatch`` with the policy's config, between reset and truncation.
        """
        cfg = self.config
        if core.config != cfg:
            raise ValueError("the core's config differs from the local planner's")
        horizon = cfg.episode_length - core.time_step
        if horizon < 1:
            raise ValueError("the core's episode has ended: reset it before planning")
        batch, num_uavs = core.num_envs, cfg.num_uavs
        members, sensor_ids, known, seen_radius_m = self.local_worlds(core)
        world_uavs, world_sensors = self.world_config.num_uavs, self.world_config.num_sensors
        rows = np.arange(batch)[:, None, None]
        uavs = core.uav_positions_m[rows, members]
        # Where each UAV sits in its own world.
        own = np.argmax(members == np.arange(num_uavs)[None, :, None], axis=-1)
        sensors = np.where(
            known[..., None], core.sensor_positions_m[rows, sensor_ids], UNKNOWN_SENSOR_M
        )
        aoi = np.where(known, core.aoi_slots[rows, sensor_ids], 1)
        bits = np.full(known.shape, cfg.data_size_bits)
        if self.observes_bits:
            bits = np.where(known, core.remaining_bits[rows, sensor_ids], bits)
        extra = world_sensors - self.known_slots
        if extra:
            # The prior's unseen SNs fill the slots after the known ones: K in all.
            count = world_sensors - known.sum(axis=-1)
            ego = np.take_along_axis(uavs, own[..., None, None], axis=-2)[..., 0, :]
            placed = self._unseen(ego, uavs, seen_radius_m[rows, members], count, world_sensors)
            first = known.sum(axis=-1, keepdims=True)
            slot = np.arange(world_sensors)
            shifted = np.clip(slot - first, 0, world_sensors - 1)
            padded_known = np.concatenate(
                [known, np.zeros((batch, num_uavs, extra), dtype=bool)], axis=-1
            )
            virtual = np.take_along_axis(placed, shifted[..., None], axis=-2)
            sensors = np.concatenate([sensors, np.zeros((batch, num_uavs, extra, 2))], axis=-2)
            sensors = np.where(padded_known[..., None], sensors, virtual)
            aoi = np.concatenate(
                [aoi, np.zeros((batch, num_uavs, extra), dtype=aoi.dtype)], axis=-1
            )
            aoi = np.where(padded_known, aoi, core.time_step + 1)
            bits = np.concatenate(
                [bits, np.full((batch, num_uavs, extra), cfg.data_size_bits)], axis=-1
            )
            known = padded_known
            sensor_ids = np.concatenate(
                [sensor_ids, np.zeros((batch, num_uavs, extra), dtype=sensor_ids.dtype)],
                axis=-1,
            )
        initial = self._serving(uavs, sensors, known, aoi)
        if self._last is not None:
            slot_chosen, last = self._last
            if slot_chosen == core.time_step - 1 and last.shape == (batch, num_uavs):
                # Its own last target, if it still sees it and its upload has not completed
                # (an SN whose upload completed in the last slot has AoI 1).
                match = known & (sensor_ids == last[..., None]) & (aoi != 1)
                remembered = np.where(match.any(axis=-1), np.argmax(match, axis=-1), FREE)
                np.put_along_axis(initial, own[..., None], remembered[..., None], axis=-1)
        flat = batch * num_uavs
        targets = self.planner.plan(
            uavs.reshape(flat, world_uavs, 2),
            sensors.reshape(flat, world_sensors, 2),
            aoi.reshape(flat, world_sensors),
            bits.reshape(flat, world_sensors),
            horizon,
            initial.reshape(flat, world_uavs),
        ).reshape(batch, num_uavs, world_uavs)
        own_target = np.take_along_axis(targets, own[..., None], axis=-1)[..., 0]
        index = np.maximum(own_target, 0)[..., None]
        chosen = np.take_along_axis(sensor_ids, index, axis=-1)[..., 0]
        is_known = np.take_along_axis(known, index, axis=-1)[..., 0]
        self._last = (core.time_step, np.where((own_target >= 0) & is_known, chosen, -1))
        ego = np.take_along_axis(uavs, own[..., None, None], axis=-2)
        return self.planner.velocities(
            ego.reshape(flat, 1, 2),
            sensors.reshape(flat, world_sensors, 2),
            own_target.reshape(flat, 1),
        ).reshape(batch, num_uavs, 2)

    def _unseen(
        self,
        ego: np.ndarray,
        uavs: np.ndarray,
        radius_m: np.ndarray,
        count: np.ndarray,
        slots: int,
    ) -> np.ndarray:
        """Where the ``spread`` prior puts each world's unseen SNs, ``(B, N, slots, 2)``.

        :param ego: each UAV's position ``(B, N, 2)``.
        :param uavs: its world's UAV positions ``(B, N, N_l, 2)``.
        :param radius_m: each member's distance to its farthest observed SN ``(B, N, N_l)``.
        :param count: unseen SNs per world ``(B, N)``: slot ``j < count`` gets one, at the
            grid point of rank ``(j + 1/2) free / count`` by distance to the UAV among the
            ``free`` points outside every disc; the other slots, and all of a world whose
            discs cover the grid, get ``UNKNOWN_SENSOR_M``.
        :param slots: the number of slots.
        """
        covered = (physics.pairwise_distance_m(uavs, self.grid_m) < radius_m[..., None]).any(-2)
        distance = np.where(covered, np.inf, physics.pairwise_distance_m(ego, self.grid_m))
        order = np.argsort(distance, axis=-1, kind="stable")
        free = (~covered).sum(axis=-1)
        slot = np.arange(slots)
        rank = ((slot + 0.5) * free[..., None] // np.maximum(count, 1)[..., None]).astype(int)
        rank = np.minimum(rank, self.grid_m.shape[0] - 1)
        point = np.take_along_axis(order, rank, axis=-1)
        placed = self.grid_m[point]
        valid = (slot < count[..., None]) & (free[..., None] > 0)
        return np.where(valid[..., None], placed, UNKNOWN_SENSOR_M)


__all__ = ["HOVER", "LOCAL_NOTE", "LocalPlannerPolicy"]
