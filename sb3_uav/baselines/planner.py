"""A full-information planner (an oracle, not a deployable policy) and a lower bound.

Both turn results into optimality gaps: ``PlannerPolicy`` is a strong team that can
actually be run, but it uses knowledge no UAV has. ``aoi_lower_bound`` is a bound that no
policy can beat, however well informed.

``PlannerPolicy`` sees the whole state of the core (every UAV and SN position, every SN's
AoI and remaining bits) and plans by simulating the rest of the episode.
``sb3_uav.evaluation.evaluate_on_heldout`` recognises it by ``sees_state = True`` and hands it
the core instead of the UAVs' observations. It is registered as ``"planner"`` in
``sb3_uav.baselines.heuristics.HEURISTICS``, so ``sb3-uav evaluate --policy planner`` runs it.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy import sparse
from scipy.optimize import Bounds, LinearConstraint, milp

from sb3_uav.envs import physics
from sb3_uav.envs.batch import UAVAoIBatch, energy_shares, uplink
from sb3_uav.envs.config import UAVAoIConfig
from sb3_uav.envs.validation import check_positive_int

ORACLE_NOTE = "oracle: sees the whole state, not a deployable policy"
"""How outputs label the planner's results."""

FREE = -1
"""Target of a UAV without one: in a rollout it follows the full-information auction."""

HOVER = -2
"""Target meaning "hover for this slot". In a rollout the UAV then follows the auction."""

# Relative slack when floating-point quotients are rounded to whole slots or uploads. It
# always errs toward a weaker bound, so rounding error never makes the bound invalid.
_ROUNDING_SLACK = 1e-9


class PlannerPolicy:
    """Oracle planner: it picks targets by rolling out the episode on the whole core state.

    **Not a deployable policy.** It reads every UAV and SN position and every SN's AoI and
    remaining bits, and it simulates the future exactly (with the wind at its mean, 0). It
    is a reference for what a team with full information and a model of the physics can do.
    Learned and heuristic results read as a gap to it.

    **Targets.** Each slot, each UAV of each layout has a *target*: an SN, or ``HOVER`` for
    this slot. A UAV flies straight toward its target SN: at full speed while it is more
    than one slot of flight from the point ``approach_m`` from the SN, then at the speed that
    stops it there. It hovers while within ``approach_m``, and keeps the SN as its target
    until the SN's upload completes.

    **Planning, each slot.** Every UAV starts from its target of the previous slot if that
    SN's upload is not complete yet. Otherwise it starts from what it wins in the auction
    below. Then UAV 0, UAV 1, ... take turns (coordinate-wise). Each tries every SN and
    ``HOVER`` as its target while the others keep their current best one, and keeps the
    target with the highest simulated return: the team reward summed to the end of the
    episode, starting from a copy of the state. A tie keeps the current target, then goes to
    the lowest SN. ``sweeps`` repeats the turns. The candidates of every layout are stacked
    into one batch, so a slot costs ``N * sweeps`` vectorised rollouts over ``B (K + 1)``
    copies of the state.

    **Rollout.** A rollout steps the core's physics on arrays, without wind
    (``step_state``). UAVs with a target fly as above. The others follow a
    **full-information auction**, rerun every slot, which is ``AuctionPolicy`` with the true
    positions and AoI of every SN. Every such UAV bids for every SN that no other UAV has as
    its target:
    ``u(n, k) = aoi_k / (T + 1) - distance_weight * ||c_k - c_n|| / area_size_m``.
    Greedy sequential assignment: the highest bid wins, and its UAV and SN leave the auction.
    Ties go to the lowest UAV, then the lowest SN. The winner flies to its SN as above. A UAV
    that wins nothing hovers.

    **Measured** on the default scenario (100 held-out layouts, evaluation seed 0): mean AoI
    4.27, return -111.9 +- 0.4, in about 5 s on one core. For comparison, ``AuctionPolicy``
    gets 6.31 and -142.4, and ``aoi_lower_bound`` gives 3.724 and -102.4. In the tuning,
    starting from the previous slot's targets gained about 1 over starting from the auction.
    Stopping right above the SN (instead of at the radius's edge, where the wind pushes
    UAVs out) gained about 1 more. A second sweep, other distance weights, and only bidding for
    SNs reachable before the end changed the return by less than its CI.

    :param config: the scenario; ``None`` uses the defaults.
    :param distance_weight: weight of the normalised distance in the rollout auction's bid
        (>= 0).
    :param approach_m: horizontal distance from its SN at which a UAV stops, in
        ``[0, comm_radius_m]``. The default 0 stops right above the SN, so the real env's
        wind rarely pushes the UAV out of the radius (a nudge back costs almost no energy).
    :param sweeps: number of coordinate-wise rounds over the UAVs per slot (>= 1).
    """

    sees_state = True
    """Marks an oracle: ``evaluate_on_heldout`` calls ``act_on_state(core)``, not ``predict``."""

    note = ORACLE_NOTE
    """How outputs label its results."""

    def __init__(
        self,
        config: UAVAoIConfig | None = None,
        distance_weight: float = 0.1,
        approach_m: float = 0.0,
        sweeps: int = 1,
    ) -> None:
        self.config = config if config is not None else UAVAoIConfig()
        if not isinstance(self.config, UAVAoIConfig):
            raise ValueError(f"config must be a UAVAoIConfig, got {type(self.config).__name__}")
        if not np.isfinite(distance_weight) or distance_weight < 0:
            raise ValueError(f"distance_weight must be a finite number >= 0, got {distance_weight}")
        if not 0.0 <= approach_m <= self.config.comm_radius_m:
            raise ValueError(
                f"approach_m must be in [0, comm_radius_m = {self.config.comm_radius_m}], "
                f"got {approach_m}"
            )
        sweeps = check_positive_int(sweeps, "sweeps")
        self.distance_weight = float(distance_weight)
        self.approach_m = float(approach_m)
        self.sweeps = int(sweeps)
        # The targets chosen in the last call, with the slot they were chosen in.
        self._last: tuple[int, np.ndarray] | None = None

    def estimated_seconds(self, n_episodes: int, max_batch: int) -> float:
        """Estimated CPU seconds of ``n_episodes`` episodes stepped ``max_batch`` at a time
        (:func:`planner_seconds`)."""
        return planner_seconds(self.config, n_episodes, max_batch)

    def act_on_state(self, core: UAVAoIBatch) -> np.ndarray:
        """Normalised velocities ``(B, N, 2)`` for the core's current state.

        Reads the core's state and never changes it. Each UAV starts its turn from its
        previous target if the core has advanced exactly one slot since the last call.

        :param core: a ``UAVAoIBatch`` with the planner's config, between reset and truncation.
        """
        if core.config != self.config:
            raise ValueError("the core's config differs from the planner's")
        horizon = self.config.episode_length - core.time_step
        if horizon < 1:
            raise ValueError("the core's episode has ended: reset it before planning")
        initial = None
        if self._last is not None:
            slot, last = self._last
            if slot == core.time_step - 1 and last.shape == (core.num_envs, self.config.num_uavs):
                # An SN whose upload completed in the last slot has AoI 1: its UAV is free.
                rows = np.arange(core.num_envs)[:, None]
                done = (last >= 0) & (core.aoi_slots[rows, np.maximum(last, 0)] == 1)
                initial = np.where(done | (last == HOVER), FREE, last)
        targets = self.plan(
            core.uav_positions_m,
            core.sensor_positions_m,
            core.aoi_slots,
            core.remaining_bits,
            horizon,
            initial,
        )
        self._last = (core.time_step, targets)
        return self.velocities(core.uav_positions_m, core.sensor_positions_m, targets)

    def plan(
        self,
        uav_positions_m: np.ndarray,
        sensor_positions_m: np.ndarray,
        aoi_slots: np.ndarray,
        remaining_bits: np.ndarray,
        horizon: int,
        initial: np.ndarray | None = None,
    ) -> np.ndarray:
        """Each UAV's target ``(B, N)`` for the next slot: an SN index or ``HOVER``.

        :param uav_positions_m: ``(B, N, 2)``.
        :param sensor_positions_m: ``(B, K, 2)``.
        :param aoi_slots: ``(B, K)``.
        :param remaining_bits: ``(B, K)``.
        :param horizon: number of slots left in the episode (>= 1), the length of every
            rollout.
        :param initial: the targets ``(B, N)`` the turns start from. ``FREE`` (or ``None``
            for all) takes the auction's assignment.
        """
        batch, num_uavs, _ = uav_positions_m.shape
        num_sensors = sensor_positions_m.shape[1]
        candidates = np.append(np.arange(num_sensors), HOVER)
        num_candidates = candidates.size
        if initial is None:
            initial = np.full((batch, num_uavs), FREE)
        targets = self._auction(uav_positions_m, sensor_positions_m, aoi_slots, initial)
        # Every candidate of every layout in one batch: layout-major, candidate-minor.
        uavs, sensors, aoi, bits = (
            np.repeat(array, num_candidates, axis=0)
            for array in (uav_positions_m, sensor_positions_m, aoi_slots, remaining_bits)
        )
        rows = np.arange(batch)
        unknown = self._unknown_sensors(sensor_positions_m)
        for _ in range(self.sweeps):
            for uav in range(num_uavs):
                trial = np.repeat(targets, num_candidates, axis=0)
                trial[:, uav] = np.tile(candidates, batch)
                returns = self.rollout(uavs, sensors, aoi, bits, trial, horizon).reshape(
                    batch, num_candidates
                )
                if unknown is not None:
                    # A sensor its planner does not know of is never a target.
                    returns[:, :num_sensors][unknown] = -np.inf
                current = np.where(targets[:, uav] == HOVER, num_sensors, targets[:, uav])
                best = np.argmax(returns, axis=-1)
                # Switch only to a strictly better target.
                keep = returns[rows, current] >= returns[rows, best]
                targets[:, uav] = np.where(keep, targets[:, uav], candidates[best])
        return targets

    def rollout(
        self,
        uav_positions_m: np.ndarray,
        sensor_positions_m: np.ndarray,
        aoi_slots: np.ndarray,
        remaining_bits: np.ndarray,
        targets: np.ndarray,
        horizon: int,
    ) -> np.ndarray:
        """Simulated return ``(B,)`` (the team reward summed over ``horizon`` slots), no wind.

        Does not change the state arrays. UAVs start with ``targets`` ``(B, N)``: an SN
        (kept until its upload completes), ``HOVER`` (for the first slot) or ``FREE``. A UAV
        without a target follows the full-information auction (see the class docstring).
        """
        positions = uav_positions_m
        aoi, bits = aoi_slots, remaining_bits
        targets = targets.copy()
        rows = np.arange(positions.shape[0])[:, None]
        returns = np.zeros(positions.shape[0])
        distance_m = physics.pairwise_distance_m(positions, sensor_positions_m)
        for step in range(horizon):
            if step == 1:
                targets[targets == HOVER] = FREE
            moves = self._auction(positions, sensor_positions_m, aoi, targets, distance_m)
            velocities = self.velocities(positions, sensor_positions_m, moves)
            positions, distance_m, aoi, bits, completed, rewards = self.step_state(
                positions, sensor_positions_m, aoi, bits, velocities
            )
            returns += rewards
            # A target is kept until its SN's upload completes.
            done = (targets >= 0) & completed[rows, np.maximum(targets, 0)]
            targets[done] = FREE
        return returns

    def step_state(
        self,
        uav_positions_m: np.ndarray,
        sensor_positions_m: np.ndarray,
        aoi_slots: np.ndarray,
        remaining_bits: np.ndarray,
        velocities: np.ndarray,
    ) -> tuple[np.ndarray, ...]:
        """One slot of ``UAVAoIBatch.step`` on arrays, without wind; the inputs are not changed.

        The uplink (TDMA or instant) and the energy weighting are the config's, through the
        functions the core uses (``uplink``, ``energy_shares``).

        :param velocities: normalised velocities ``(B, N, 2)``, projected onto the unit disc
            as the core does.
        :return: ``(uav_positions_m, uav_to_sensor_distance_m (B, N, K), aoi_slots,
            remaining_bits, completed (B, K), rewards (B,))`` after the slot.
        """
        cfg = self.config
        velocities = physics.project_to_unit_disc(velocities)
        positions = physics.move_uavs(
            uav_positions_m, velocities, 0.0, cfg.max_speed_mps, cfg.slot_s, cfg.area_size_m
        )
        distance_m = physics.pairwise_distance_m(positions, sensor_positions_m)
        *_, bits, aoi, completed = uplink(cfg, distance_m, remaining_bits, aoi_slots)
        energy = energy_shares(cfg, velocities)
        collided = physics.collisions(positions, cfg.collision_distance_m)
        rewards = self._team_reward(sensor_positions_m, aoi, energy, collided)
        return positions, distance_m, aoi, bits, completed, rewards

    def _unknown_sensors(self, sensor_positions_m: np.ndarray) -> np.ndarray | None:
        """Which SNs ``(B, K)`` the planner must neither target nor count (None: all are
        known, as for this full-information planner; ``LocalPlannerPolicy``'s worlds pad with
        unknown ones)."""
        return None

    def _team_reward(
        self,
        sensor_positions_m: np.ndarray,
        aoi_slots: np.ndarray,
        energy: np.ndarray,
        collided: np.ndarray,
    ) -> np.ndarray:
        """The reward a rollout sums: the team reward of the config (a planner of part of
        the team weighs its part as the whole team's reward does)."""
        cfg = self.config
        return physics.team_reward(
            aoi_slots, energy, collided, cfg.aoi_weight, cfg.collision_penalty
        )

    def _auction(
        self,
        uav_positions_m: np.ndarray,
        sensor_positions_m: np.ndarray,
        aoi_slots: np.ndarray,
        targets: np.ndarray,
        distance_m: np.ndarray | None = None,
    ) -> np.ndarray:
        """``targets`` with every ``FREE`` UAV given the SN it wins in the full-information
        auction, or ``HOVER`` if it wins none."""
        cfg = self.config
        if distance_m is None:
            distance_m = physics.pairwise_distance_m(uav_positions_m, sensor_positions_m)
        batch, num_uavs, num_sensors = distance_m.shape
        bids = (
            aoi_slots[:, None, :] / (cfg.episode_length + 1)
            - self.distance_weight / cfg.area_size_m * distance_m
        )
        free = targets == FREE
        claimed = np.zeros((batch, num_sensors), dtype=bool)
        has_target = targets >= 0
        claimed[np.nonzero(has_target)[0], targets[has_target]] = True
        unknown = self._unknown_sensors(sensor_positions_m)
        if unknown is not None:
            claimed |= unknown
        bids[~(free[:, :, None] & ~claimed[:, None, :])] = -np.inf
        flat = bids.reshape(batch, -1)  # a view: masking ``bids`` masks ``flat``
        result = np.where(free, HOVER, targets)
        rows = np.arange(batch)
        for _ in range(min(num_uavs, num_sensors)):
            best = np.argmax(flat, axis=-1)
            live = flat[rows, best] > -np.inf
            if not live.any():
                break
            envs = rows[live]
            winner, sensor = np.divmod(best[live], num_sensors)
            result[envs, winner] = sensor
            bids[envs, winner, :] = -np.inf
            bids[envs, :, sensor] = -np.inf
        return result

    def velocities(
        self, uav_positions_m: np.ndarray, sensor_positions_m: np.ndarray, targets: np.ndarray
    ) -> np.ndarray:
        """Normalised velocities ``(B, N, 2)`` toward each UAV's target SN (0 without one).

        A UAV flies straight at its SN: at full speed until it is less than one slot of
        flight from ``approach_m`` of the SN, then at the speed that stops it there. It
        hovers within ``approach_m``.

        :param targets: ``(B, N)`` SN indices; negative values (``HOVER``, ``FREE``) hover.
        """
        cfg = self.config
        index = np.maximum(targets, 0)[..., None]
        offset = np.take_along_axis(sensor_positions_m, index, axis=1) - uav_positions_m
        distance = np.sqrt(offset[..., 0] ** 2 + offset[..., 1] ** 2)
        travel = np.where(targets >= 0, np.maximum(distance - self.approach_m, 0.0), 0.0)
        flying = travel > 0
        speed = np.minimum(travel / (cfg.max_speed_mps * cfg.slot_s), 1.0)
        scale = np.where(flying, speed / np.where(flying, distance, 1.0), 0.0)
        return offset * scale[..., None]


PLANNER_COST = (2.407e-4, 5.954e-6, 2.201e-8, 0.0)
"""``(p, q, r, s)``: a batch of B planner episodes costs about
``T^2 N (p + q m) + B T^2 N^2 K (K + 1) (r + s m)`` CPU seconds, ``m = min(N, K)``.

Each of the T slots rolls out the rest of the episode (T/2 slots on average) once per UAV, so
a batch makes about ``T^2 N / 2`` rollout steps, each over the ``B (K + 1)`` candidate copies
of the state, with N x K distances and bids per copy and ``m`` auction rounds. The first term
is NumPy's per-call overhead, shared by the batch, the second the arithmetic. Fitted by
``perf/planner_cost.py`` (docs/performance.md, "Planner and bound cost")."""

LONG_PLANNER_SECONDS = 600.0
"""``sb3-uav evaluate --policy planner`` refuses a run estimated above this (10 minutes)
unless ``--allow-long`` is given."""


def planner_seconds(config: UAVAoIConfig, n_episodes: int, max_batch: int) -> float:
    """The estimated CPU seconds of evaluating ``PlannerPolicy`` on ``n_episodes`` episodes
    of ``config`` stepped at most ``max_batch`` at a time (:data:`PLANNER_COST`; the bound,
    about a second, is not included).

    :param config: the scenario.
    :param n_episodes: the episodes evaluated (>= 1).
    :param max_batch: the largest batch of episodes stepped together (>= 1;
        ``sb3_uav.evaluation.MAX_ENVS_PER_BATCH`` in an evaluation).
    """
    n_episodes = check_positive_int(n_episodes, "n_episodes")
    max_batch = check_positive_int(max_batch, "max_batch")
    p, q, r, s = PLANNER_COST
    length, team, sensors = config.episode_length, config.num_uavs, config.num_sensors
    rounds = min(team, sensors)
    steps = float(length) ** 2 * team
    overhead = steps * (p + q * rounds)
    per_episode = steps * team * sensors * (sensors + 1) * (r + s * rounds)
    batches = -(-n_episodes // max_batch)
    return batches * overhead + n_episodes * per_episode


class AoILowerBound(NamedTuple):
    """Bounds that hold for every policy and every layout of a scenario.

    Both bound the cost from below: the mean AoI from below, and so the return (a negative
    cost) from above.

    :param mean_aoi: the episode-mean AoI is at least this.
    :param episode_return: the episode return is at most this.
    """

    mean_aoi: float
    episode_return: float

    def describe(self) -> str:
        """One line for the evaluation table."""
        return (
            f"lower bound (any policy): mean AoI >= {self.mean_aoi:.4g}, "
            f"return <= {self.episode_return:.4g}"
        )

    def to_dict(self) -> dict[str, float | str]:
        """JSON-friendly: both bounds and what they mean."""
        return {
            "mean_aoi": self.mean_aoi,
            "episode_return": self.episode_return,
            "holds_for": "any policy: mean AoI >= mean_aoi, return <= episode_return",
        }


def max_uplink_rate_bps(config: UAVAoIConfig) -> float:
    """R_max, an upper bound on the bits per second the whole uplink carries in a slot.

    TDMA gives each of the ``|K_t|`` active SNs ``W / |K_t| log2(1 + P h_k / sigma^2)``, so
    their rates sum to at most ``W log2(1 + P h_max / sigma^2)``. Here h_max is the largest
    mean gain. When ``los_loss_db >= nlos_loss_db`` it is h(0), the gain directly below a UAV:
    a shorter distance lowers the path loss and raises the LoS probability. Otherwise
    ``H^-alpha mu_NLoS`` bounds the gain at every distance, since ``d >= H`` and the mean
    extra loss is at most ``max(mu_LoS, mu_NLoS)``.

    :param config: the scenario.
    """
    cfg = config
    if cfg.los_loss_db >= cfg.nlos_loss_db:
        gain = float(
            physics.channel_gain(
                np.array(0.0),
                cfg.altitude_m,
                cfg.path_loss_exponent,
                cfg.los_loss_db,
                cfg.nlos_loss_db,
                cfg.los_a,
                cfg.los_b,
            )
        )
    else:
        gain = cfg.altitude_m ** (-cfg.path_loss_exponent) * float(
            physics.db_to_linear(cfg.nlos_loss_db)
        )
    snr = cfg.tx_power_w * gain / cfg.noise_power_w
    return cfg.bandwidth_hz * math.log2(1.0 + snr)


def completion_capacity(config: UAVAoIConfig) -> np.ndarray:
    """``c(t) = floor(R_max delta t / S)`` for t = 1..T, ``(T,)`` ints.

    No policy completes more than ``c(t)`` uploads in slots 1..t.

    :param config: the scenario.
    """
    per_slot = max_uplink_rate_bps(config) * config.slot_s / config.data_size_bits
    slots = np.arange(1, config.episode_length + 1)
    return np.floor(per_slot * slots * (1.0 + _ROUNDING_SLACK)).astype(np.int64)


BOUND_MAX_EPISODE_LENGTH = 200
"""``sb3-uav evaluate`` computes :func:`aoi_lower_bound` up to this episode length (about
1.5 s at T = 200; the MILP has O(T^2) variables) and skips it with a note beyond."""


def aoi_lower_bound(config: UAVAoIConfig | None = None) -> AoILowerBound:
    """The least episode-mean AoI any policy can reach, and the return bound that follows.

    **Capacity.** The uplink carries at most ``R_max delta`` bits per slot in total
    (``max_uplink_rate_bps``). An upload completes only once its S bits have been sent, and
    bits sent in earlier slots count toward it (partial transmission). Each completion
    therefore uses S bits of the cumulative capacity, and at most
    ``c(t) = floor(R_max delta t / S)`` uploads complete in slots 1..t. A single SN also
    sends its next packet only after its previous upload completes, at most ``R_max delta``
    bits per slot. So two completions of one SN, and its first completion after slot 0, are
    at least ``g = ceil(S / (R_max delta))`` slots apart.

    **AoI of a schedule.** Each SN starts at AoI 1, as if it completed at slot 0. In slot t
    the AoI (after eq. (2)) is 1 if the SN completes and its previous value + 1 otherwise.
    Completions at slots ``a < b`` with none in between give AoI ``2, 3, ..., b - a`` in
    slots ``a + 1 .. b - 1`` and 1 at b. That segment sums to ``(b - a)(b - a + 1) / 2``.
    After the last completion a, the AoI is ``2 .. T - a + 1`` in slots ``a + 1 .. T``, which
    sums to ``(T - a + 1)(T - a + 2) / 2 - 1``.

    **Exact optimisation: a min-cost flow with side constraints, solved as a MILP.** Take the
    nodes 0, 1, ..., T and a sink. An SN's completion times are a path 0 -> a_1 -> ... ->
    sink. The arcs ``a -> b`` (``b - a >= g``) cost the segment sums above, and the arcs
    ``a -> sink`` cost the tail sums. The bound treats the SNs as interchangeable, so a
    schedule of all K SNs is an integer flow of K units from 0 to the sink, and by flow
    decomposition every such flow is a schedule. The flow through node t is the number of
    completions in slot t, and it is at most K, as an SN completes at most once per slot.
    The capacity adds the side constraints
    ``sum_{s <= t} (flow through s) <= c(t)``. The minimum total cost over integer flows
    (``scipy.optimize.milp``; O(T^2) variables: 0.02 s at T = 25, about 1.5 s at T = 200)
    is the least AoI sum over the SNs and
    slots. Divided by ``K T`` it is the bound on the mean AoI. The MILP is exact for this
    relaxation of the env: it keeps only the capacity and per-SN constraints, so no policy
    can do better.

    **Return.** The reward is
    ``-(lambda mean_k AoI_k + (1 - lambda) sum_n C_n / C_max) - penalty * #colliding``.
    Each UAV's energy is at least ``C_min / C_max`` (hovering), and collisions only cost. So
    every episode return is at most
    ``-(lambda T mean_aoi_bound + (1 - lambda) T N C_min / C_max)``. This bound is not tight:
    hovering everywhere cannot also reach the AoI bound. Under another energy weighting
    (``energy_normalisation``, ``energy_weight``, ``energy_over_uavs``) the hovering share
    of that weighting replaces ``C_min / C_max`` (0 for ``"min-max"``).

    :param config: the scenario; ``None`` uses the defaults.
    :raises ValueError: ``config.uplink == "instant"``. The bound is the uplink's capacity,
        and the instant uplink has none: any number of covered SNs complete in a slot, and a
        layout with every SN under a UAV's start reaches AoI 1, so the only bound that holds
        for every layout is the trivial ``mean AoI >= 1``.
    """
    cfg = config if config is not None else UAVAoIConfig()
    if not isinstance(cfg, UAVAoIConfig):
        raise ValueError(f"config must be a UAVAoIConfig, got {type(cfg).__name__}")
    if cfg.uplink != "tdma":
        raise ValueError(
            f"aoi_lower_bound needs uplink='tdma', got uplink={cfg.uplink!r}: the bound is the "
            "TDMA uplink's capacity, and the instant uplink has none (every covered SN "
            "completes at once), so no layout-independent bound above mean AoI 1 exists"
        )
    horizon, num_sensors = cfg.episode_length, cfg.num_sensors
    capacity = completion_capacity(cfg)
    per_slot = max_uplink_rate_bps(cfg) * cfg.slot_s / cfg.data_size_bits
    min_gap = max(1, math.ceil(1.0 / per_slot * (1.0 - _ROUNDING_SLACK)))

    # Variables: arcs a -> b, then tail arcs a -> sink (a = 0..T), then the completions
    # y_t of slots t = 1..T.
    start, end = np.triu_indices(horizon + 1, k=1)
    keep = end - start >= min_gap
    start, end = start[keep], end[keep]
    num_arcs = start.size
    tail_start = np.arange(horizon + 1)
    num_vars = num_arcs + (horizon + 1) + horizon
    gap = end - start
    rest = horizon - tail_start
    cost = np.concatenate([gap * (gap + 1) / 2, (rest + 1) * (rest + 2) / 2 - 1, np.zeros(horizon)])

    arc = np.arange(num_arcs)
    tail = num_arcs + tail_start
    completion = num_arcs + horizon + 1 + np.arange(horizon)
    # Rows 0..T: flow conservation (out - in = K at node 0, 0 elsewhere). Rows T+1..2T:
    # y_t - inflow(t) = 0. Rows 2T+1..3T: sum_{s <= t} y_s <= c(t).
    node_rows = np.arange(horizon)
    cum_t, cum_s = np.tril_indices(horizon)
    blocks = [
        (start, arc, 1.0),  # an arc leaves its start node
        (end, arc, -1.0),  # and enters its end node
        (horizon + end, arc, -1.0),  # the y-row of its end slot (end >= 1)
        (tail_start, tail, 1.0),  # a tail arc leaves its node
        (horizon + 1 + node_rows, completion, 1.0),  # y_t
        (2 * horizon + 1 + cum_t, completion[cum_s], 1.0),  # sum_{s <= t} y_s
    ]
    rows = np.concatenate([block[0] for block in blocks])
    cols = np.concatenate([block[1] for block in blocks])
    values = np.concatenate([np.full(block[0].size, block[2]) for block in blocks])
    matrix = sparse.csr_array((values, (rows, cols)), shape=(3 * horizon + 1, num_vars))
    low = np.concatenate([[num_sensors], np.zeros(2 * horizon), np.full(horizon, -np.inf)])
    high = np.concatenate([[num_sensors], np.zeros(2 * horizon), capacity])
    result = milp(
        cost,
        constraints=LinearConstraint(matrix, low, high),
        integrality=np.ones(num_vars),
        bounds=Bounds(0, num_sensors),
    )
    if result.status != 0:
        raise RuntimeError(f"the AoI lower-bound MILP did not solve: {result.message}")
    mean_aoi = float(round(result.fun)) / (num_sensors * horizon)
    # One hovering UAV's share: C_min / C_max itself at the paper's energy weighting.
    hover = float(energy_shares(cfg, np.zeros((cfg.num_uavs, 2)))[0])
    energy = (1.0 - cfg.aoi_weight) * horizon * cfg.num_uavs * hover
    return AoILowerBound(mean_aoi, -(cfg.aoi_weight * horizon * mean_aoi + energy))
