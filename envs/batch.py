"""The batched simulator core: B independent scenarios x N UAVs x K SNs in one numpy call.

Every public view (PettingZoo, the centralized Gymnasium env, the SB3 vector envs) is a view
of this class. It never loops in Python over environments, UAVs or sensors.

All B environments share one clock: they are reset together and truncate together after
``episode_length`` steps. The core does **not** reset finished environments itself; stepping
after truncation raises ``RuntimeError`` until ``reset`` is called.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
from gymnasium.utils import seeding

from . import physics
from .config import UAVAoIConfig, check_core_memory
from .observation import ObservationLayout, global_states, local_observations
from .validation import FLOAT_MAX, check_options, check_positive_int, check_seed, real_array

RESET_OPTIONS = ("uav_positions", "sensor_positions")
"""The reset options the core reads (positions in metres)."""


def uplink(
    config: UAVAoIConfig,
    distance_m: np.ndarray,
    remaining_bits: np.ndarray,
    aoi_slots: np.ndarray,
) -> tuple[np.ndarray, ...]:
    """Association, channel, TDMA rate and eq. (2) for UAV-to-SN distances ``(..., N, K)``.

    The uplink of one slot, shared by the core, its shadow worlds and the planner's rollouts;
    the inputs are not changed. With ``config.uplink == "instant"`` the rate of an active SN
    is infinite (``physics.instant_rate_bps``): its upload completes in the slot it is
    covered, and no channel is evaluated.

    :return: ``(serving_uav, active, rate_bps, remaining_bits, aoi_slots, completed)``, each
        ``(..., K)``.
    """
    cfg = config
    serving_uav, nearest_m, active = physics.associate(distance_m, cfg.comm_radius_m)
    if cfg.uplink == "instant":
        rate_bps = physics.instant_rate_bps(active)
        remaining_bits, aoi_slots, completed = physics.transmit(
            remaining_bits, aoi_slots, rate_bps, active, cfg.slot_s, cfg.data_size_bits
        )
        return serving_uav, active, rate_bps, remaining_bits, aoi_slots, completed
    # The channel of an inactive SN is never used (its rate is 0): evaluate the costly
    # transcendental functions for the active ones only.
    gain = np.zeros_like(nearest_m)
    gain[active] = physics.channel_gain(
        nearest_m[active],
        cfg.altitude_m,
        cfg.path_loss_exponent,
        cfg.los_loss_db,
        cfg.nlos_loss_db,
        cfg.los_a,
        cfg.los_b,
    )
    rate_bps = physics.tdma_rate_bps(
        gain, active, cfg.bandwidth_hz, cfg.tx_power_w, cfg.noise_power_w
    )
    remaining_bits, aoi_slots, completed = physics.transmit(
        remaining_bits, aoi_slots, rate_bps, active, cfg.slot_s, cfg.data_size_bits
    )
    return serving_uav, active, rate_bps, remaining_bits, aoi_slots, completed


def energy_shares(
    config: UAVAoIConfig, velocities: np.ndarray, energy_fraction: np.ndarray | None = None
) -> np.ndarray:
    """Each UAV's share ``(..., N)`` of the reward's energy term under ``config``'s energy
    weighting (``physics.energy_cost``); shared by the core, its shadow worlds, the planner
    and the lower bound.

    :param velocities: the projected, normalised commands ``(..., N, 2)``.
    :param energy_fraction: their ``C_n / C_max``, if the caller has it.
    """
    return physics.energy_cost(
        velocities,
        config.speed_ratio_sq,
        config.energy_normalisation,
        config.energy_weight,
        config.energy_over_uavs,
        energy_fraction,
    )


class UAVAoIBatch:
    """B independent copies of the UAV/SN scenario, stepped in one vectorised call.

    :param config: the scenario; ``None`` uses the defaults.
    :param num_envs: batch size B (>= 1).
    """

    def __init__(self, config: UAVAoIConfig | None = None, num_envs: int = 1) -> None:
        num_envs = check_positive_int(num_envs, "num_envs")
        self.config = config if config is not None else UAVAoIConfig()
        if not isinstance(self.config, UAVAoIConfig):
            raise ValueError(f"config must be a UAVAoIConfig, got {type(self.config).__name__}")
        self.num_envs = int(num_envs)
        check_core_memory(self.config, self.num_envs)
        self.layout = ObservationLayout.from_config(self.config)
        self.observation_low, self.observation_high = self.layout.bounds()
        self.np_random, self.np_random_seed = seeding.np_random(None)
        n, k, b = self.config.num_uavs, self.config.num_sensors, self.num_envs
        self.uav_positions_m = np.zeros((b, n, 2))
        self.sensor_positions_m = np.zeros((b, k, 2))
        self.aoi_slots = np.ones((b, k), dtype=np.int64)
        self.remaining_bits = np.full((b, k), self.config.data_size_bits)
        self._reset_shadows()
        self.time_step = 0
        self._needs_reset = True

    def _reset_shadows(self) -> None:
        """Shadow copies ``(B, N, K)`` of the SNs' AoI and buffers, copy n without UAV n (used
        by ``reward_mode="difference"``); at a reset they equal the real ones."""
        n = self.config.num_uavs
        self.shadow_aoi_slots = np.repeat(self.aoi_slots[:, None], n, axis=1)
        self.shadow_remaining_bits = np.repeat(self.remaining_bits[:, None], n, axis=1)

    @property
    def observation_size(self) -> int:
        """Length of one UAV's local observation."""
        return self.layout.size

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None) -> np.ndarray:
        """Place SNs and UAVs and return the observations ``(B, N, obs_dim)`` (float32).

        :param seed: reseeds the single ``np_random`` of the batch when given (an integer
            >= 0; a bool, float or string raises TypeError).
        :param options: a dict with optional ``uav_positions`` and ``sensor_positions`` in
            metres, shaped ``(N, 2)`` / ``(K, 2)`` (same layout in every env) or ``(B, N, 2)``
            / ``(B, K, 2)``; anything not given is drawn uniformly in the area. A rejected
            seed or option raises before anything changes.
        """
        # Every argument is checked before anything changes: a rejected reset leaves the
        # batch (generator included) as it was.
        seed = check_seed(seed)
        options = check_options(options, RESET_OPTIONS)
        unknown = sorted(map(str, set(options) - set(RESET_OPTIONS)))
        if unknown:
            # A warning, not an error: generic tools (PettingZoo's api tests among them) pass
            # options of their own.
            warnings.warn(
                f"ignoring unknown reset option(s) {unknown}; "
                "known: 'uav_positions', 'sensor_positions'",
                stacklevel=3,
            )
        cfg, b = self.config, self.num_envs
        sensor_positions = self._positions_option(
            options.get("sensor_positions"), "sensor_positions", cfg.num_sensors
        )
        uav_positions = self._positions_option(
            options.get("uav_positions"), "uav_positions", cfg.num_uavs
        )
        if seed is not None:
            self.np_random, self.np_random_seed = seeding.np_random(seed)
        area = cfg.area_size_m
        # Sensors are drawn first so a given UAV layout does not change the sensor draw.
        if sensor_positions is None:
            sensor_positions = self.np_random.uniform(0.0, area, (b, cfg.num_sensors, 2))
        self.sensor_positions_m = sensor_positions
        if uav_positions is None:
            uav_positions = self.np_random.uniform(0.0, area, (b, cfg.num_uavs, 2))
        self.uav_positions_m = uav_positions
        self.aoi_slots = np.ones((b, cfg.num_sensors), dtype=np.int64)
        self.remaining_bits = np.full((b, cfg.num_sensors), cfg.data_size_bits)
        self._reset_shadows()
        self.time_step = 0
        self._needs_reset = False
        return self.observe()

    def _positions_option(self, value: Any, name: str, count: int) -> np.ndarray | None:
        if value is None:
            return None
        positions = real_array(value, f"reset option {name!r} (positions in metres)")
        b = self.num_envs
        if positions.shape == (count, 2):
            positions = np.broadcast_to(positions, (b, count, 2))
        if positions.shape != (b, count, 2):
            raise ValueError(
                f"reset option {name!r} must have shape ({count}, 2) or ({b}, {count}, 2), "
                f"got {positions.shape}"
            )
        area = self.config.area_size_m
        if not np.all(np.isfinite(positions)) or positions.min() < 0 or positions.max() > area:
            raise ValueError(f"reset option {name!r} must lie inside the area [0, {area}]^2 metres")
        return positions.copy()

    def observe(
        self,
        uav_to_sensor_distance_m: np.ndarray | None = None,
        uav_separation_m: np.ndarray | None = None,
    ) -> np.ndarray:
        """Current observations ``(B, N, obs_dim)`` float32 (see sb3_uav.envs.observation).

        :param uav_to_sensor_distance_m: ``(B, N, K)`` distances, if the step has them.
        :param uav_separation_m: ``(B, N, N)`` UAV distances (``physics.uav_separation_m``),
            if the step has them.
        """
        return local_observations(
            self.uav_positions_m,
            self.sensor_positions_m,
            self.aoi_slots,
            self.config,
            uav_to_sensor_distance_m,
            uav_separation_m,
        )

    def states(self) -> np.ndarray:
        """The global state of each copy ``(B, 2 N + 4 K)`` (``observation.global_states``)."""
        return global_states(
            self.uav_positions_m,
            self.sensor_positions_m,
            self.aoi_slots,
            self.remaining_bits,
            self.config,
        )

    def validate_actions(self, actions: np.ndarray) -> np.ndarray:
        """Check shape ``(B, N, 2)``, real dtype and finiteness; return the actions as float64.

        :raises TypeError: not real numbers (bool, complex, strings, None, objects).
        :raises ValueError: another shape, or NaN/inf (naming the UAV and env).
        """
        return self._checked_actions(actions)[0]

    def _checked_actions(self, actions: Any) -> tuple[np.ndarray, float]:
        """``validate_actions`` and the largest ``|component|`` (which the projection reuses)."""
        expected = (self.num_envs, self.config.num_uavs, 2)
        actions = real_array(actions, "actions", expected)
        # One reduction finds NaN/inf (the comparison fails for them) and the peak at once.
        peak = float(np.abs(actions).max())
        if not peak <= FLOAT_MAX:
            finite = np.isfinite(actions).all(axis=-1)
            env_idx, uav_idx = np.argwhere(~finite)[0]
            raise ValueError(
                f"action of UAV {uav_idx} in env {env_idx} is not finite: "
                f"{actions[env_idx, uav_idx].tolist()}"
            )
        return actions, peak

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """Advance every env by one slot, in the paper's order (see docs/environment.md).

        :param actions: normalised velocities ``(B, N, 2)``; finite values outside the unit
            disc (however large) are projected onto it, NaN/inf raise ``ValueError``, values
            that are not real numbers (bool, complex, strings) ``TypeError``, before anything
            changes.
        :return: ``(obs (B, N, obs_dim), rewards (B,), truncated (B,), info)``; ``info`` holds
            arrays: ``aoi`` (B, K) slots, ``mean_aoi`` (B,), ``energy`` (B, N) as C_n / C_max,
            ``collided`` (B, N), ``served`` (B, N) uploads completed to each UAV,
            ``active`` (B, K), ``serving_uav`` (B, K) (-1 when inactive), ``rate_bps`` (B, K),
            ``completed`` (B, K), ``agent_reward`` (B, N): the reward each UAV is trained on
            (the team reward in ``reward_mode="team"``, ``r - r_{-n}`` in ``"difference"``).
        """
        return self._step(*self._checked_actions(actions))

    def _step(
        self, actions: np.ndarray, peak: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """``step`` with actions already checked: float64 ``(B, N, 2)``, all finite, and
        ``peak = max |component|`` (the PettingZoo view checks them once, naming the agent)."""
        if self._needs_reset:
            raise RuntimeError("call reset() before step() (the episode has ended or not begun)")
        cfg = self.config
        velocities = physics.project_to_unit_disc(actions, max_abs=peak)
        if cfg.wind_std_mps > 0:
            wind_mps = self.np_random.normal(0.0, cfg.wind_std_mps, velocities.shape)
        else:
            wind_mps = np.zeros_like(velocities)
        self.uav_positions_m = physics.move_uavs(
            self.uav_positions_m,
            velocities,
            wind_mps,
            cfg.max_speed_mps,
            cfg.slot_s,
            cfg.area_size_m,
        )

        distance_m = physics.pairwise_distance_m(self.uav_positions_m, self.sensor_positions_m)
        serving_uav, active, rate_bps, self.remaining_bits, self.aoi_slots, completed = uplink(
            self.config, distance_m, self.remaining_bits, self.aoi_slots
        )
        energy = physics.normalised_energy(velocities, cfg.speed_ratio_sq)
        shares = energy_shares(cfg, velocities, energy)
        separation_m = physics.uav_separation_m(self.uav_positions_m)
        collided = physics.collisions(self.uav_positions_m, cfg.collision_distance_m, separation_m)
        rewards = physics.team_reward(
            self.aoi_slots, shares, collided, cfg.aoi_weight, cfg.collision_penalty
        )
        if cfg.reward_mode == "difference":
            agent_rewards = self._difference_rewards(distance_m, separation_m, shares, collided)
        else:
            agent_rewards = np.repeat(rewards[:, None], cfg.num_uavs, axis=1)
        # Uploads completed per (env, UAV): count the serving UAV's flat index of each
        # completed SN, instead of comparing every SN with every UAV.
        serving_flat = serving_uav + cfg.num_uavs * np.arange(self.num_envs)[:, None]
        served = np.bincount(
            serving_flat[completed], minlength=self.num_envs * cfg.num_uavs
        ).reshape(self.num_envs, cfg.num_uavs)

        self.time_step += 1
        truncated = np.full(self.num_envs, self.time_step >= cfg.episode_length)
        self._needs_reset = bool(truncated[0])
        info = {
            "aoi": self.aoi_slots.copy(),
            "mean_aoi": self.aoi_slots.mean(axis=-1),
            "energy": energy,
            "collided": collided,
            "served": served,
            "active": active,
            "serving_uav": np.where(active, serving_uav, -1),
            "rate_bps": rate_bps,
            "completed": completed,
            "agent_reward": agent_rewards,
        }
        return self.observe(distance_m, separation_m), rewards, truncated, info

    def _difference_rewards(
        self,
        distance_m: np.ndarray,
        separation_m: np.ndarray,
        energy: np.ndarray,
        collided: np.ndarray,
    ) -> np.ndarray:
        """Advance the N shadow worlds (one without each UAV) and return ``r - r_{-n}`` (B, N).

        All N counterfactuals are one extra batch axis: the distances with UAV n's row at
        ``inf`` go through the same uplink as the real world (TDMA or instant).

        :param energy: each UAV's share of the energy term (``energy_shares``).
        """
        cfg = self.config
        *_, self.shadow_remaining_bits, self.shadow_aoi_slots, _ = uplink(
            cfg,
            physics.without_each_uav(distance_m),
            self.shadow_remaining_bits,
            self.shadow_aoi_slots,
        )
        separation_without = physics.without_each_uav(separation_m)
        absent = np.arange(cfg.num_uavs)
        separation_without[..., absent, :, absent] = np.inf
        collided_without = np.any(separation_without < cfg.collision_distance_m, axis=-1)
        return physics.difference_reward(
            self.aoi_slots,
            self.shadow_aoi_slots,
            energy,
            collided,
            collided_without,
            cfg.aoi_weight,
            cfg.collision_penalty,
        )
