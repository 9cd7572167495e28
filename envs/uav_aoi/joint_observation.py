"""Each agent's joint observation: its own local observation and its neighbours'.

A CADTC message travels as an observation: agent j's message is ``e(o_j)`` with the shared
encoder, so agent n computes it from ``o_j`` exactly as j would send it. The joint observation
of agent n therefore carries ``o_n``, the local observations of its ``observed_uavs`` nearest
other UAVs ordered by distance, and a validity mask::

    [ o_n (d), o_{j_1} (d), ..., o_{j_M} (d), valid_1, ..., valid_M ]

A missing neighbour (fewer than M other UAVs) is all zeros with ``valid = 0``; valid
neighbours always come first. :class:`JointObservationLayout` is the one definition of this
layout, read by the wrapper below and by the CADTC features extractor. Lost, late or noisy
messages (``message_channel.MessageChannel``) change the neighbour blocks and the mask, so
a dropped neighbour may leave a gap before a valid one.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo.utils.wrappers import BaseParallelWrapper

from ..observation import OWN_FEATURES, SENSOR_FEATURES, UAV_FEATURES, nearest_other_uavs


@dataclass(frozen=True)
class JointObservationLayout:
    """Where the own, neighbour and mask parts of a joint observation lie.

    :param local_size: length d of one local observation.
    :param num_neighbours: M, the number of neighbour slots (the config's ``observed_uavs``).
    """

    local_size: int
    num_neighbours: int

    def __post_init__(self) -> None:
        if self.local_size < 1:
            raise ValueError(f"local_size must be >= 1, got {self.local_size}")
        if self.num_neighbours < 0:
            raise ValueError(f"num_neighbours must be >= 0, got {self.num_neighbours}")

    @classmethod
    def from_observation_size(cls, size: int, num_neighbours: int) -> JointObservationLayout:
        """Recover the layout from a flat joint-observation size and M.

        The local observation has ``d = 2 + 4 M_s + 3 M`` entries (sb3_uav.envs.observation), so the
        joint size ``(M + 1) d + M`` determines ``M_s``; a size that fits no ``M_s >= 1``
        raises ValueError.
        """
        local_total = size - num_neighbours
        if num_neighbours < 0 or local_total <= 0 or local_total % (num_neighbours + 1):
            raise ValueError(_size_error(size, num_neighbours))
        local_size = local_total // (num_neighbours + 1)
        sensor_part = local_size - OWN_FEATURES - UAV_FEATURES * num_neighbours
        if sensor_part < SENSOR_FEATURES or sensor_part % SENSOR_FEATURES:
            raise ValueError(_size_error(size, num_neighbours))
        return cls(local_size, num_neighbours)

    @property
    def own_slice(self) -> slice:
        return slice(0, self.local_size)

    @property
    def neighbours_slice(self) -> slice:
        return slice(self.local_size, self.local_size * (self.num_neighbours + 1))

    @property
    def mask_slice(self) -> slice:
        start = self.neighbours_slice.stop
        return slice(start, start + self.num_neighbours)

    @property
    def size(self) -> int:
        return self.mask_slice.stop

    def bounds(self, local_low: np.ndarray, local_high: np.ndarray) -> tuple[np.ndarray, ...]:
        """Joint ``(low, high)`` from the local observation's bounds."""
        mask_low = np.zeros(self.num_neighbours, dtype=np.float32)
        mask_high = np.ones(self.num_neighbours, dtype=np.float32)
        repeats = self.num_neighbours + 1
        low = np.concatenate([np.tile(local_low, repeats), mask_low])
        high = np.concatenate([np.tile(local_high, repeats), mask_high])
        return low.astype(np.float32), high.astype(np.float32)


def _size_error(size: int, num_neighbours: int) -> str:
    return (
        f"an observation of size {size} is not a joint observation with "
        f"num_neighbours={num_neighbours}; build the env with the joint-observation wrapper "
        "and pass the scenario's observed_uavs as num_neighbours"
    )


def joint_observations(
    local_obs: np.ndarray,
    uav_positions_m: np.ndarray,
    num_neighbours: int,
    sent: np.ndarray | None = None,
    deliver: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None,
) -> np.ndarray:
    """Joint observations ``(B, N, (M + 1) d + M)`` from local ones ``(B, N, d)``.

    :param uav_positions_m: ``(B, N, 2)``, used to pick each UAV's nearest other UAVs.
    :param num_neighbours: M.
    :param sent: the local observations ``(B, N, d)`` the neighbours' messages carry
        (``None``: ``local_obs``; a delayed channel sends older ones).
    :param deliver: ``deliver(messages (B, N, M, d), valid (B, N, M)) -> (messages, valid)``,
        what a message channel does to them (``message_channel.MessageLink``); a neighbour
        left invalid is zeroed, as a missing one.
    """
    batch_size, num_uavs, local_size = local_obs.shape
    layout = JointObservationLayout(local_size, num_neighbours)
    neighbour_idx, valid = nearest_other_uavs(uav_positions_m, num_neighbours)
    batch = np.arange(batch_size)[:, None, None]
    messages = (local_obs if sent is None else sent)[batch, neighbour_idx]
    if deliver is not None:
        messages, valid = deliver(messages, valid)
    neighbours = np.where(valid[..., None], messages, 0.0)
    joint = np.empty((batch_size, num_uavs, layout.size), dtype=np.float32)
    joint[..., layout.own_slice] = local_obs
    joint[..., layout.neighbours_slice] = neighbours.reshape(batch_size, num_uavs, -1)
    joint[..., layout.mask_slice] = valid
    return joint


def core_joint_observations(core: Any) -> np.ndarray:
    """Joint observations of every UAV of a ``UAVAoIBatch`` in its current state."""
    return joint_observations(core.observe(), core.uav_positions_m, core.config.observed_uavs)


class JointObservationWrapper(BaseParallelWrapper):
    """Gives every agent of a ``uav_aoi_v0`` ParallelEnv its joint observation.

    :param env: a ``uav_aoi_v0.parallel_env(...)`` (possibly already wrapped).
    """

    def __init__(self, env: Any) -> None:
        super().__init__(env)
        unwrapped = env.unwrapped
        local_space = unwrapped.observation_space(unwrapped.possible_agents[0])
        self.layout = JointObservationLayout(local_space.shape[0], unwrapped.config.observed_uavs)
        low, high = self.layout.bounds(local_space.low, local_space.high)
        self._joint_space = spaces.Box(low, high, dtype=np.float32)

    def observation_space(self, agent: str) -> spaces.Box:
        self.env.observation_space(agent)  # validates the agent name
        return self._joint_space

    def _joint(self, observations: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        if not observations:
            return observations
        unwrapped = self.env.unwrapped
        agents = unwrapped.possible_agents
        local = np.stack([observations[agent] for agent in agents])[None]
        joint = joint_observations(
            local, unwrapped.core.uav_positions_m, self.layout.num_neighbours
        )[0]
        return {agent: joint[n] for n, agent in enumerate(agents) if agent in observations}

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None):
        observations, infos = self.env.reset(seed=seed, options=options)
        return self._joint(observations), infos

    def step(self, actions: dict[str, np.ndarray]):
        observations, rewards, terminations, truncations, infos = self.env.step(actions)
        return self._joint(observations), rewards, terminations, truncations, infos
