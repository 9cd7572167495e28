"""What one VecEnv slot of :class:`sb3_uav.vec_env.UAVVecEnv` sees: the slot views."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces

from sb3_uav.envs import ObservationLayout, UAVAoIBatch, UAVAoIConfig
from sb3_uav.envs.observation import global_state_size
from sb3_uav.envs.uav_aoi.joint_observation import JointObservationLayout, joint_observations
from sb3_uav.envs.uav_aoi.message_channel import MessageChannel, MessageLink

__all__ = ["VIEWS", "CentralizedView", "JointView", "LocalView", "SlotView"]


class SlotView(ABC):
    """What one VecEnv slot sees of the batched core: its spaces, observation, reward, info.

    A view lays the core's B copies x N UAVs out as ``B * slots_per_copy`` slots, copy-major:
    the slots of copy i are ``i * slots_per_copy`` to ``(i + 1) * slots_per_copy - 1``.

    :param config: the scenario.
    """

    name: ClassVar[str]
    """The view's name, as ``UAVVecEnv(view=...)`` calls it."""
    slots_per_copy: int
    """VecEnv slots per env copy."""
    observation_space: spaces.Box
    """One slot's observation space."""
    action_space: spaces.Box
    """One slot's action space."""

    def __init__(self, config: UAVAoIConfig) -> None:
        # Each subclass sets slots_per_copy and its spaces on construction, once: plain
        # attributes, which the VecEnv and the model build read without a call.
        self.config = config
        low, high = ObservationLayout.from_config(config).bounds()
        self.local_space = spaces.Box(low, high, dtype=np.float32)
        """One UAV's local observation space (that of the PettingZoo env)."""

    @abstractmethod
    def observations(self, core: UAVAoIBatch, local: np.ndarray) -> np.ndarray:
        """Slot observations ``(B * slots_per_copy, *observation_space.shape)``.

        :param core: the batch, in the state the observations describe.
        :param local: its local observations ``(B, N, d)``.
        """

    def core_observations(self, core: UAVAoIBatch, local: np.ndarray | None = None) -> np.ndarray:
        """What a model trained on this view reads at execution, one row per UAV: the slot
        observations laid out ``(B, N, d')``, the input ``sb3_uav.evaluation.evaluate_on_heldout``
        gives the model each slot (the centralized view's ``(N, d)`` slot is its N rows).

        :param core: the batch, in the state the observations describe.
        :param local: its local observations ``(B, N, d)``, if already computed (by the
            reset or step that reached this state); None: ``core.observe()``.
        """
        local = core.observe() if local is None else local
        return self.observations(core, local).reshape(core.num_envs, self.config.num_uavs, -1)

    @property
    def reads_local(self) -> bool:
        """Whether :meth:`core_observations` are the core's local observations as they are."""
        return False

    @abstractmethod
    def rewards(self, team: np.ndarray, agent: np.ndarray) -> np.ndarray:
        """Slot rewards ``(B * slots_per_copy,)`` as float32.

        :param team: the team rewards ``(B,)``.
        :param agent: the reward each UAV is trained on, ``info["agent_reward"]`` ``(B, N)``.
        """

    @abstractmethod
    def infos(self, team: np.ndarray, info: dict[str, np.ndarray]) -> list[dict[str, Any]]:
        """One fresh info dict per slot from the core's step ``info`` and team rewards."""

    @abstractmethod
    def joint_actions(self, actions: np.ndarray) -> np.ndarray:
        """The core's ``(B, N, 2)`` actions from slot actions ``(B * slots_per_copy, ...)``."""

    @abstractmethod
    def slot_of(self, copy: int, uav: int) -> int:
        """The slot that acts for UAV ``uav`` of copy ``copy``."""

    @abstractmethod
    def slot_agent(self, slot: int) -> tuple[int, str | None]:
        """``(copy, agent name)`` of a slot; the name is None when the slot acts for all UAVs."""

    def seed(self, seed: int) -> None:
        """Seed the view's own randomness, at a seeded reset of the VecEnv (the message
        channel of :class:`JointView`); a view without any ignores it.

        :param seed: the env's seed.
        """
        return

    def reset_infos(self, core: UAVAoIBatch) -> list[dict[str, Any]]:
        """One info dict per slot after a reset: ``{"mean_aoi": ...}``, as the PettingZoo and
        centralized envs return from ``reset``."""
        mean_aoi = np.repeat(core.aoi_slots.mean(axis=-1), self.slots_per_copy).tolist()
        return [{"mean_aoi": value} for value in mean_aoi]


class LocalView(SlotView):
    """One slot per (copy, UAV): its local observation and the reward it is trained on.

    Infos hold, per slot, what the PettingZoo env gives each agent: ``mean_aoi``, ``energy``
    (its ``C_n / C_max``), ``collided``, ``served``, ``active_sensors`` and ``team_reward``.

    :param config: the scenario.
    :param with_state: follow each observation with its copy's global state
        (``UAVAoIBatch.states``), for a critic or value function that sees the full state
        (``critic_observation="state"``); the policy's actor slices it off.
    """

    name = "local"

    def __init__(self, config: UAVAoIConfig, with_state: bool = False) -> None:
        super().__init__(config)
        self.with_state = bool(with_state)
        self.slots_per_copy = config.num_uavs
        self.observation_space = self._with_state_space(self.local_space)
        self.action_space = _UNIT_ACTION

    def _with_state_space(self, space: spaces.Box) -> spaces.Box:
        """``space``, followed by the global state's entries when the view has them."""
        if not self.with_state:
            return space
        size = global_state_size(self.config)
        low = np.concatenate([space.low, np.zeros(size, dtype=np.float32)])
        high = np.concatenate([space.high, np.ones(size, dtype=np.float32)])
        return spaces.Box(low, high, dtype=np.float32)

    def _with_states(self, core: UAVAoIBatch, observations: np.ndarray) -> np.ndarray:
        """Slot ``observations`` ``(B * N, s)``, each followed by its copy's global state."""
        if not self.with_state:
            return observations
        states = np.repeat(core.states(), self.config.num_uavs, axis=0)
        return np.concatenate([observations, states], axis=-1)

    def observations(self, core: UAVAoIBatch, local: np.ndarray) -> np.ndarray:
        return self._with_states(core, self._observed(core, local))

    def core_observations(self, core: UAVAoIBatch, local: np.ndarray | None = None) -> np.ndarray:
        """As :meth:`SlotView.core_observations`, zeros standing in for the global state: no
        UAV observes it at execution (the actor slices it off, ``sb3_uav.global_state``)."""
        local = core.observe() if local is None else local
        observed = self._observed(core, local)
        if self.with_state:
            zeros = np.zeros((len(observed), global_state_size(self.config)), dtype=np.float32)
            observed = np.concatenate([observed, zeros], axis=-1)
        return observed.reshape(core.num_envs, self.config.num_uavs, -1)

    def _observed(self, core: UAVAoIBatch, local: np.ndarray) -> np.ndarray:
        """What each slot's UAV observes ``(B * N, s)``, before any global state."""
        return local.reshape(-1, local.shape[-1])

    @property
    def reads_local(self) -> bool:
        return not self.with_state

    def rewards(self, team: np.ndarray, agent: np.ndarray) -> np.ndarray:
        return agent.reshape(-1).astype(np.float32)

    def infos(self, team: np.ndarray, info: dict[str, np.ndarray]) -> list[dict[str, Any]]:
        n = self.config.num_uavs
        # Python scalars, built with one tolist() per key: a dict per slot is the cost here.
        return [
            {
                "mean_aoi": aoi,
                "energy": energy,
                "collided": collided,
                "served": served,
                "active_sensors": active,
                "team_reward": reward,
            }
            for aoi, energy, collided, served, active, reward in zip(
                np.repeat(info["mean_aoi"], n).tolist(),
                info["energy"].ravel().tolist(),
                info["collided"].ravel().tolist(),
                info["served"].ravel().tolist(),
                np.repeat(info["active"].sum(axis=-1), n).tolist(),
                np.repeat(team, n).tolist(),
                strict=True,
            )
        ]

    def joint_actions(self, actions: np.ndarray) -> np.ndarray:
        return actions.reshape(-1, self.config.num_uavs, 2)

    def slot_of(self, copy: int, uav: int) -> int:
        return int(copy) * self.config.num_uavs + int(uav)

    def slot_agent(self, slot: int) -> tuple[int, str | None]:
        copy, uav = divmod(int(slot), self.config.num_uavs)
        return copy, f"uav_{uav}"


class JointView(LocalView):
    """:class:`LocalView` whose observation is each UAV's joint observation (CADTC's input):
    ``[o_n, o_{j_1}, ..., o_{j_M}, valid_1, ..., valid_M]`` with ``M = config.observed_uavs``
    (``sb3_uav.envs.uav_aoi.joint_observation``).

    :param config: the scenario.
    :param message_channel: lost, late or noisy neighbour messages
        (``sb3_uav.envs.uav_aoi.message_channel``), drawn by the view's own generator, seeded
        with the env's seed at each seeded reset; ``None``: every message arrives.
    :param with_state: as :class:`LocalView`'s, after the joint observation.
    """

    name = "joint"

    def __init__(
        self,
        config: UAVAoIConfig,
        message_channel: MessageChannel | None = None,
        with_state: bool = False,
    ) -> None:
        super().__init__(config, with_state)
        self.layout = JointObservationLayout(self.local_space.shape[0], config.observed_uavs)
        low, high = self.layout.bounds(self.local_space.low, self.local_space.high)
        self.observation_space = self._with_state_space(spaces.Box(low, high, dtype=np.float32))
        self.message_channel = message_channel
        self.link = None
        if message_channel is not None and not message_channel.is_perfect:
            self.link = MessageLink(
                message_channel, self.layout, self.local_space.low, self.local_space.high
            )

    def seed(self, seed: int) -> None:
        if self.link is not None:
            self.link.seed(seed)

    @property
    def reads_local(self) -> bool:
        return False

    def _observed(self, core: UAVAoIBatch, local: np.ndarray) -> np.ndarray:
        if self.link is not None:
            joint = self.link.observe(local, core.uav_positions_m, core.time_step)
        else:
            joint = joint_observations(local, core.uav_positions_m, self.layout.num_neighbours)
        return joint.reshape(-1, self.layout.size)


class CentralizedView(SlotView):
    """One slot per copy (MADDPG): observation ``(N, d)``, action ``(N, 2)``, team reward.

    The spaces are those of ``sb3_uav.envs.UAVAoICentralizedEnv``; infos hold the core's step arrays
    of the copy (``aoi`` (K,), ``mean_aoi``, ``energy`` (N,), ``collided`` (N,), ``served``
    (N,), ``agent_reward`` (N,), ...), as that env's ``step`` returns them.
    """

    name = "centralized"

    def __init__(self, config: UAVAoIConfig) -> None:
        super().__init__(config)
        n = config.num_uavs
        self.slots_per_copy = 1
        self.observation_space = spaces.Box(
            np.tile(self.local_space.low, (n, 1)),
            np.tile(self.local_space.high, (n, 1)),
            dtype=np.float32,
        )
        self.action_space = spaces.Box(-1.0, 1.0, (n, 2), dtype=np.float32)

    def observations(self, core: UAVAoIBatch, local: np.ndarray) -> np.ndarray:
        return local

    @property
    def reads_local(self) -> bool:
        return True

    def rewards(self, team: np.ndarray, agent: np.ndarray) -> np.ndarray:
        return team.astype(np.float32)

    def infos(self, team: np.ndarray, info: dict[str, np.ndarray]) -> list[dict[str, Any]]:
        return [{key: value[copy] for key, value in info.items()} for copy in range(len(team))]

    def joint_actions(self, actions: np.ndarray) -> np.ndarray:
        return actions

    def slot_of(self, copy: int, uav: int) -> int:
        return int(copy)

    def slot_agent(self, slot: int) -> tuple[int, str | None]:
        return int(slot), None


_UNIT_ACTION = spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)

VIEWS: dict[str, type[SlotView]] = {
    view.name: view for view in (LocalView, JointView, CentralizedView)
}
"""The views by name: ``UAVVecEnv(view="local" | "joint" | "centralized")``."""
