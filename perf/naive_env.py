"""A naive, loop-per-agent, loop-per-sensor reference of the UAV AoI step (benchmark baseline).

This is the denominator of the speed-ups in ``perf/env_throughput.py``: one
environment written the way MPE-style research code is (plain Python lists, ``for`` loops
over UAVs and sensors, the ``math`` module), doing the same work per step as
``sb3_uav.envs.UAVAoIBatch.step`` for B = 1: project the actions, move with wind, associate each SN
with its nearest UAV, TDMA rates, partial transmission and AoI, energy, collisions, team
reward, the per-UAV info, and every UAV's next local observation. The formulas and their
order are those of ``envs/physics.py``, ``envs/batch.py`` and ``envs/observation.py``, so
``tests/test_naive_env.py`` can check that both give the same trajectory.

It is deliberately *not* a straw man: it skips the channel maths of inactive SNs, takes its
actions as plain lists and returns plain lists, all of which favour it in the comparison.
It is not part of the package and is not meant for training.
"""

from __future__ import annotations

import math
import random
from collections.abc import Sequence
from typing import Any

from sb3_uav.envs.config import UAVAoIConfig


class NaiveUAVAoIEnv:
    """One UAV/SN scenario stepped with Python loops; same dynamics as ``UAVAoIBatch``.

    :param config: the scenario (``None``: defaults).
    """

    def __init__(self, config: UAVAoIConfig | None = None) -> None:
        self.config = config if config is not None else UAVAoIConfig()
        self.rng = random.Random()
        cfg = self.config
        self.tx_power_w = cfg.tx_power_mw / 1000.0
        self.noise_power_w = 10.0 ** ((cfg.noise_power_dbm - 30.0) / 10.0)
        self.los_gain = 10.0 ** (cfg.los_loss_db / 10.0)
        self.nlos_gain = 10.0 ** (cfg.nlos_loss_db / 10.0)
        self.uav_positions: list[list[float]] = []
        self.sensor_positions: list[list[float]] = []
        self.aoi: list[int] = []
        self.remaining_bits: list[float] = []
        self.time_step = 0

    def reset(
        self,
        seed: int | None = None,
        uav_positions: Sequence[Sequence[float]] | None = None,
        sensor_positions: Sequence[Sequence[float]] | None = None,
    ) -> list[list[float]]:
        """Place SNs, then UAVs (uniformly unless given), and return every UAV's observation.

        :param seed: reseeds this env's ``random.Random`` when given.
        :param uav_positions: ``N`` pairs of metres, or ``None`` to draw them.
        :param sensor_positions: ``K`` pairs of metres, or ``None`` to draw them.
        """
        if seed is not None:
            self.rng.seed(seed)
        cfg = self.config
        area = cfg.area_size_m
        if sensor_positions is None:
            sensor_positions = [
                [self.rng.uniform(0.0, area), self.rng.uniform(0.0, area)]
                for _ in range(cfg.num_sensors)
            ]
        if uav_positions is None:
            uav_positions = [
                [self.rng.uniform(0.0, area), self.rng.uniform(0.0, area)]
                for _ in range(cfg.num_uavs)
            ]
        self.sensor_positions = [[float(x), float(y)] for x, y in sensor_positions]
        self.uav_positions = [[float(x), float(y)] for x, y in uav_positions]
        self.aoi = [1] * cfg.num_sensors
        self.remaining_bits = [cfg.data_size_bits] * cfg.num_sensors
        self.time_step = 0
        return self.observe(self.sensor_distances())

    def sensor_distances(self) -> list[list[float]]:
        """Horizontal distance from every UAV to every SN, ``[n][k]`` in metres."""
        distances = []
        for ux, uy in self.uav_positions:
            row = []
            for sx, sy in self.sensor_positions:
                dx = ux - sx
                dy = uy - sy
                row.append(math.sqrt(dx * dx + dy * dy))
            distances.append(row)
        return distances

    def step(
        self, actions: Sequence[Sequence[float]]
    ) -> tuple[list[list[float]], float, bool, dict[str, Any]]:
        """Advance one slot; ``actions`` are N normalised velocities ``(vx, vy)``.

        :return: ``(observations, team reward, truncated, info)``, ``info`` holding the same
            keys as ``UAVAoIBatch.step`` as plain lists.
        """
        cfg = self.config
        num_uavs, num_sensors = cfg.num_uavs, cfg.num_sensors
        area = cfg.area_size_m

        velocities = []
        for n in range(num_uavs):
            vx, vy = actions[n]
            if not (math.isfinite(vx) and math.isfinite(vy)):
                raise ValueError(f"action of UAV {n} is not finite: {[vx, vy]}")
            scale = max(math.sqrt(vx * vx + vy * vy), 1.0)
            velocities.append((vx / scale, vy / scale))

        for n in range(num_uavs):
            vx, vy = velocities[n]
            if cfg.wind_std_mps > 0:
                wx = self.rng.gauss(0.0, cfg.wind_std_mps)
                wy = self.rng.gauss(0.0, cfg.wind_std_mps)
            else:
                wx = wy = 0.0
            position = self.uav_positions[n]
            x = position[0] + (vx * cfg.max_speed_mps + wx) * cfg.slot_s
            y = position[1] + (vy * cfg.max_speed_mps + wy) * cfg.slot_s
            position[0] = min(max(x, 0.0), area)
            position[1] = min(max(y, 0.0), area)

        distances = self.sensor_distances()

        serving_uav = [0] * num_sensors
        nearest = [0.0] * num_sensors
        active = [False] * num_sensors
        for k in range(num_sensors):
            best = 0
            for n in range(1, num_uavs):
                if distances[n][k] < distances[best][k]:
                    best = n
            serving_uav[k] = best
            nearest[k] = distances[best][k]
            active[k] = nearest[k] <= cfg.comm_radius_m
        num_active = max(sum(active), 1)

        rate_bps = [0.0] * num_sensors
        completed = [False] * num_sensors
        for k in range(num_sensors):
            if active[k]:
                horizontal = nearest[k]
                distance_3d = math.sqrt(horizontal**2 + cfg.altitude_m**2)
                theta = math.degrees(math.atan2(cfg.altitude_m, horizontal))
                p_los = 1.0 / (1.0 + cfg.los_a * math.exp(-cfg.los_b * (theta - cfg.los_a)))
                mean_loss = p_los * self.los_gain + (1.0 - p_los) * self.nlos_gain
                gain = distance_3d ** (-cfg.path_loss_exponent) * mean_loss
                rate_bps[k] = (
                    cfg.bandwidth_hz
                    / num_active
                    * math.log2(1.0 + self.tx_power_w * gain / self.noise_power_w)
                )
                sent_bits = rate_bps[k] * cfg.slot_s
                if self.remaining_bits[k] <= sent_bits:
                    completed[k] = True
                    self.remaining_bits[k] = cfg.data_size_bits
                    self.aoi[k] = 1
                else:
                    self.remaining_bits[k] -= sent_bits
                    self.aoi[k] += 1
            else:
                self.aoi[k] += 1

        speed_ratio_sq = cfg.speed_ratio_sq
        energy = []
        for vx, vy in velocities:
            speed_sq = vx * vx + vy * vy
            energy.append((1.0 + 3.0 * speed_sq * speed_ratio_sq) / (1.0 + 3.0 * speed_ratio_sq))

        collided = [False] * num_uavs
        for n in range(num_uavs):
            xn, yn = self.uav_positions[n]
            for m in range(num_uavs):
                if m != n:
                    dx = xn - self.uav_positions[m][0]
                    dy = yn - self.uav_positions[m][1]
                    if math.sqrt(dx * dx + dy * dy) < cfg.collision_distance_m:
                        collided[n] = True

        aoi_mean = sum(self.aoi) / num_sensors
        cost = cfg.aoi_weight * aoi_mean + (1.0 - cfg.aoi_weight) * sum(energy)
        reward = -cost - cfg.collision_penalty * sum(collided)

        served = [0] * num_uavs
        for k in range(num_sensors):
            if completed[k]:
                served[serving_uav[k]] += 1

        self.time_step += 1
        truncated = self.time_step >= cfg.episode_length
        info = {
            "aoi": list(self.aoi),
            "mean_aoi": aoi_mean,
            "energy": energy,
            "collided": collided,
            "served": served,
            "active": active,
            "serving_uav": [serving_uav[k] if active[k] else -1 for k in range(num_sensors)],
            "rate_bps": rate_bps,
            "completed": completed,
        }
        return self.observe(distances), reward, truncated, info

    def observe(self, distances: list[list[float]]) -> list[list[float]]:
        """Every UAV's local observation (the layout of ``sb3_uav.envs.observation``), as lists."""
        cfg = self.config
        area = cfg.area_size_m
        num_uavs = cfg.num_uavs
        aoi_scale = cfg.episode_length + 1
        observations = []
        for n in range(num_uavs):
            ux, uy = self.uav_positions[n]
            obs = [ux / area, uy / area]

            by_distance = sorted((distances[n][k], k) for k in range(cfg.num_sensors))
            for j in range(cfg.observed_sensors):
                if j < len(by_distance):
                    k = by_distance[j][1]
                    sx, sy = self.sensor_positions[k]
                    obs += [(sx - ux) / area, (sy - uy) / area, self.aoi[k] / aoi_scale, 1.0]
                else:
                    obs += [0.0, 0.0, 0.0, 0.0]

            others = []
            for m in range(num_uavs):
                if m != n:
                    mx, my = self.uav_positions[m]
                    dx = ux - mx
                    dy = uy - my
                    others.append((math.sqrt(dx * dx + dy * dy), m))
            others.sort()
            for j in range(cfg.observed_uavs):
                if j < len(others):
                    mx, my = self.uav_positions[others[j][1]]
                    obs += [(mx - ux) / area, (my - uy) / area, 1.0]
                else:
                    obs += [0.0, 0.0, 0.0]
            observations.append(obs)
        return observations
