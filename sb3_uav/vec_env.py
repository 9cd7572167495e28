"""Native SB3 VecEnvs over the batched core: one ``UAVAoIBatch`` steps every env copy at once.

:class:`UAVVecEnv` runs ``sb3_uav.envs.UAVAoIBatch(config, n_envs)`` (B copies x N UAVs, one numpy
call per step) as an SB3 ``VecEnv``. A :class:`SlotView` says what one VecEnv slot sees:

- ``"local"`` (:class:`LocalView`, parameter sharing): one slot per (copy, UAV), slot ``s`` is
  UAV ``s % N`` of copy ``s // N``; observation = that UAV's local observation, reward = the
  reward it is trained on, ``info["agent_reward"]`` of the core (the team reward, or its
  difference reward when ``config.reward_mode == "difference"``);
- ``"joint"`` (:class:`JointView`, CADTC): the same slots and rewards, observation = the joint
  observation (own, nearest neighbours' local observations, validity mask; see
  ``sb3_uav.envs.uav_aoi.joint_observation``);
- ``"centralized"`` (:class:`CentralizedView`, MADDPG): one slot per copy, observation
  ``(N, d)`` (row n = UAV n's local observation), action ``(N, 2)``, reward = the team reward.

:func:`make_uav_vec_env`, :func:`make_cadtc_vec_env` and :func:`make_centralized_vec_env` build
them. Any other PettingZoo ParallelEnv goes through the generic SuperSuit bridge,
:func:`sb3_uav.pettingzoo_vec_env` (:mod:`sb3_uav.pettingzoo_bridge`), which is also what
``make_uav_vec_env(pettingzoo_wrapper=...)`` uses.
"""

from __future__ import annotations

import numbers
import time
import warnings
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from copy import deepcopy
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import (
    VecEnvIndices,
    VecEnvObs,
    VecEnvStepReturn,
    tile_images,
)

from sb3_uav.envs import ObservationLayout, UAVAoIBatch, UAVAoIConfig, uav_aoi_v0
from sb3_uav.envs.uav_aoi.joint_observation import (
    JointObservationLayout,
    core_joint_observations,
    joint_observations,
)
from sb3_uav.envs.uav_aoi.message_channel import MessageChannel, MessageLink
from sb3_uav.envs.uav_aoi.uav_aoi import UAVAoIParallelEnv, resolve_config
from sb3_uav.envs.validation import describe

if TYPE_CHECKING:
    from collections.abc import Callable

    from pettingzoo import ParallelEnv

    from sb3_uav.envs.uav_aoi.rendering import UAVAoIRenderer

__all__ = [
    "VIEWS",
    "CentralizedView",
    "EnvCopy",
    "JointView",
    "LocalView",
    "SlotView",
    "UAVVecEnv",
    "make_cadtc_vec_env",
    "make_centralized_vec_env",
    "make_uav_vec_env",
]


# -- views: what one slot sees ---------------------------------------------------------------


class SlotView(ABC):
    """What one VecEnv slot sees of the batched core: its spaces, observation, reward, info.

    A view lays the core's B copies x N UAVs out as ``B * slots_per_copy`` slots, copy-major:
    the slots of copy i are ``i * slots_per_copy`` to ``(i + 1) * slots_per_copy - 1``.

    :param config: the scenario.
    """

    name: ClassVar[str]
    """The view's name, as ``UAVVecEnv(view=...)`` calls it."""

    core_observations: ClassVar[Callable[[UAVAoIBatch], np.ndarray] | None] = None
    """What a model trained on this view reads in evaluation, ``(B, N, d')`` from a core's
    state (``observation_fn`` of ``sb3_uav.evaluation.evaluate_on_heldout``); None: the core's
    local observations."""

    def __init__(self, config: UAVAoIConfig) -> None:
        self.config = config
        low, high = ObservationLayout.from_config(config).bounds()
        self.local_space = spaces.Box(low, high, dtype=np.float32)
        """One UAV's local observation space (that of the PettingZoo env)."""

    @property
    @abstractmethod
    def slots_per_copy(self) -> int:
        """VecEnv slots per env copy."""

    @property
    @abstractmethod
    def observation_space(self) -> spaces.Box:
        """One slot's observation space."""

    @property
    @abstractmethod
    def action_space(self) -> spaces.Box:
        """One slot's action space."""

    @abstractmethod
    def observations(self, core: UAVAoIBatch, local: np.ndarray) -> np.ndarray:
        """Slot observations ``(B * slots_per_copy, *observation_space.shape)``.

        :param core: the batch, in the state the observations describe.
        :param local: its local observations ``(B, N, d)``.
        """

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
    """

    name = "local"

    @property
    def slots_per_copy(self) -> int:
        return self.config.num_uavs

    @property
    def observation_space(self) -> spaces.Box:
        return self.local_space

    @property
    def action_space(self) -> spaces.Box:
        return _UNIT_ACTION

    def observations(self, core: UAVAoIBatch, local: np.ndarray) -> np.ndarray:
        return local.reshape(-1, local.shape[-1])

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
    """

    name = "joint"
    core_observations = staticmethod(core_joint_observations)

    def __init__(self, config: UAVAoIConfig, message_channel: MessageChannel | None = None) -> None:
        super().__init__(config)
        self.layout = JointObservationLayout(self.local_space.shape[0], config.observed_uavs)
        low, high = self.layout.bounds(self.local_space.low, self.local_space.high)
        self._joint_space = spaces.Box(low, high, dtype=np.float32)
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
    def observation_space(self) -> spaces.Box:
        return self._joint_space

    def observations(self, core: UAVAoIBatch, local: np.ndarray) -> np.ndarray:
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
        self._observation_space = spaces.Box(
            np.tile(self.local_space.low, (n, 1)),
            np.tile(self.local_space.high, (n, 1)),
            dtype=np.float32,
        )
        self._action_space = spaces.Box(-1.0, 1.0, (n, 2), dtype=np.float32)

    @property
    def slots_per_copy(self) -> int:
        return 1

    @property
    def observation_space(self) -> spaces.Box:
        return self._observation_space

    @property
    def action_space(self) -> spaces.Box:
        return self._action_space

    def observations(self, core: UAVAoIBatch, local: np.ndarray) -> np.ndarray:
        return local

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


# -- the VecEnv --------------------------------------------------------------------------------


class EnvCopy:
    """One env copy of a :class:`UAVVecEnv`, what ``get_attr``, ``set_attr`` and
    ``env_method`` reach for its slots (the counterpart of the ParallelEnv behind a slot of the
    SuperSuit bridge): the scenario, read-only views of the copy's state, ``state()`` and
    ``render()``. ``set_attr`` stores attributes here, per copy.

    :param venv: the VecEnv.
    :param index: the copy's index in the batch.
    """

    metadata = UAVAoIParallelEnv.metadata

    def __init__(self, venv: UAVVecEnv, index: int) -> None:
        self._venv = venv
        self.index = index

    @property
    def config(self) -> UAVAoIConfig:
        return self._venv.config

    @property
    def core(self) -> UAVAoIBatch:
        """The whole batch this copy is row ``index`` of."""
        return self._venv.core

    @property
    def render_mode(self) -> str | None:
        return self._venv._render_mode

    @property
    def possible_agents(self) -> list[str]:
        return list(self._venv.possible_agents)

    @property
    def uav_positions(self) -> np.ndarray:
        """UAV positions ``(N, 2)`` in metres (read-only copy)."""
        return _read_only(self.core.uav_positions_m[self.index])

    @property
    def sensor_positions(self) -> np.ndarray:
        """SN positions ``(K, 2)`` in metres (read-only copy)."""
        return _read_only(self.core.sensor_positions_m[self.index])

    @property
    def aoi(self) -> np.ndarray:
        """Current AoI of every SN ``(K,)`` in slots (read-only copy)."""
        return _read_only(self.core.aoi_slots[self.index])

    @property
    def remaining_bits(self) -> np.ndarray:
        """Data left in each SN's buffer ``(K,)`` in bits (read-only copy)."""
        return _read_only(self.core.remaining_bits[self.index])

    def state(self) -> np.ndarray:
        """Global state, as ``UAVAoIParallelEnv.state``: UAV and SN positions over the area
        size, then the AoIs over ``episode_length + 1``."""
        cfg, core, i = self.config, self.core, self.index
        return np.concatenate(
            [
                core.uav_positions_m[i].ravel() / cfg.area_size_m,
                core.sensor_positions_m[i].ravel() / cfg.area_size_m,
                core.aoi_slots[i] / (cfg.episode_length + 1),
            ]
        ).astype(np.float32)

    def render(self) -> np.ndarray | None:
        """Draw this copy (``envs/uav_aoi/rendering.py``): an RGB frame in ``rgb_array`` mode,
        a window in ``human`` mode (None), nothing without a render mode."""
        return self._venv._render_copy(self.index)


class UAVVecEnv(VecEnv):
    """SB3 VecEnv over ``UAVAoIBatch(config, n_envs)``: all copies stepped in one numpy call.

    ``num_envs == n_envs * view.slots_per_copy``; slot ``s`` belongs to copy
    ``s // slots_per_env`` (see :class:`SlotView` for what it sees). All copies share one
    clock: every ``episode_length`` steps they end together, by truncation, and reset at once:

    - ``dones`` is True for every slot, ``infos[s]["TimeLimit.truncated"]`` is True (so SB3
      bootstraps), ``infos[s]["terminal_observation"]`` is the slot's last observation, and
      the returned observations are the first ones of the next episode;
    - with ``monitor``, ``infos[s]["episode"] = {"r", "l", "t"}`` as SB3's ``VecMonitor``
      adds it: ``r`` is the sum of the slot's own rewards over the episode (the team reward,
      or its difference reward in ``reward_mode="difference"``; the team reward for the
      centralized view), ``l`` the episode length, ``t`` the seconds since construction. It
      fills ``model.ep_info_buffer`` and ``rollout/ep_rew_mean``;
    - ``reset_infos`` holds each slot's reset info (``{"mean_aoi": ...}``).

    **Seeding.** One generator, the batch's, draws every copy's layout (copies differ) and
    wind. ``seed(s)`` seeds it with ``s`` at the next ``reset()`` only, SB3's convention since
    gym 0.26 (``model.set_random_seed`` calls it), so seeding then resetting reproduces;
    auto-resets continue the generator. ``seed(None)`` draws ``s`` from ``np.random``.

    **Options.** ``set_options`` takes a dict (every copy: positions ``(N, 2)``/``(K, 2)`` or
    per copy ``(B, N, 2)``/``(B, K, 2)``), a list of ``n_envs`` dicts (one per copy) or SB3's
    list of ``num_envs`` dicts (copy i uses slot ``i * slots_per_env``'s), with the core's
    ``uav_positions``/``sensor_positions`` in metres; they apply to the next ``reset()`` only.
    Copies reset together, so a per-copy option must be given for every copy or for none.

    **Actions** are checked before any copy steps, so a rejected step changes nothing: shape
    ``(num_envs, *action_space.shape)`` (ValueError with the expected shape, naming the slot
    whose action is misshapen when the slots are given one by one), real numbers (TypeError
    for bool, complex, strings, None) and finite values (ValueError naming the slot, copy and
    agent).

    ``get_attr``/``set_attr``/``env_method`` act on an :class:`EnvCopy` per copy (once per
    copy, the result repeated for each of its slots). ``env_is_wrapped`` is always False: the
    copies are rows of one core, not wrapped envs (wrap this VecEnv with SB3's VecEnvWrappers).
    ``render()`` tiles one frame per copy (``rgb_array``) or shows copy 0 (``human``, also
    redrawn at every step and reset).

    :param config: the scenario (``None``: the defaults).
    :param n_envs: env copies B (>= 1).
    :param view: what a slot sees: ``"local"``, ``"joint"``, ``"centralized"`` (see
        :data:`VIEWS`) or a :class:`SlotView` built for ``config``.
    :param seed: seed of the batch generator at the first ``reset()``; ``None`` draws one from
        ``np.random``.
    :param monitor: add ``info["episode"]`` at the end of each episode.
    :param render_mode: ``None``, ``"rgb_array"`` or ``"human"``.
    """

    def __init__(
        self,
        config: UAVAoIConfig | None = None,
        n_envs: int = 1,
        view: str | SlotView = "local",
        seed: int | None = None,
        monitor: bool = True,
        render_mode: str | None = None,
    ) -> None:
        _check_count("n_envs", n_envs)
        render_modes = UAVAoIParallelEnv.metadata["render_modes"]
        if render_mode is not None and render_mode not in render_modes:
            raise ValueError(
                f"render_mode must be None or one of {render_modes}, got {render_mode!r}"
            )
        self.core = UAVAoIBatch(config, num_envs=int(n_envs))
        self.config: UAVAoIConfig = self.core.config
        self.view = _resolve_view(view, self.config)
        self.num_copies = int(n_envs)
        self.slots_per_env = self.view.slots_per_copy
        self.possible_agents = [f"uav_{n}" for n in range(self.config.num_uavs)]
        self.monitor = bool(monitor)
        self._render_mode = render_mode
        self._copies = [EnvCopy(self, copy) for copy in range(self.num_copies)]
        # VecEnv.__init__ reads render_mode through get_attr: the copies exist by now.
        super().__init__(
            self.num_copies * self.slots_per_env,
            self.view.observation_space,
            self.view.action_space,
        )
        self._action_shape = (self.num_envs, *self.action_space.shape)
        self._actions: np.ndarray | None = None
        self._episode_returns = np.zeros(self.num_envs)
        self._episode_length = 0
        self._t_start = time.time()
        self._pending_seed: int | None = None
        self._pending_options: dict[str, Any] | None = None
        self._trail_m: list[np.ndarray] = []
        self._renderers: dict[int, UAVAoIRenderer] = {}
        self.seed(seed)

    # -- slot bookkeeping ----------------------------------------------------------------------
    def split_slots(self, array: np.ndarray) -> np.ndarray:
        """``(num_envs, ...)`` -> ``(n_envs, slots_per_env, ...)``: ``out[i, n]`` is the n-th
        slot of copy i (UAV n in the per-agent views)."""
        array = np.asarray(array)
        if array.shape[:1] != (self.num_envs,):
            raise ValueError(
                f"expected a leading dimension of num_envs={self.num_envs}, got {array.shape}"
            )
        return array.reshape(self.num_copies, self.slots_per_env, *array.shape[1:])

    def merge_slots(self, array: np.ndarray) -> np.ndarray:
        """``(n_envs, slots_per_env, ...)`` -> ``(num_envs, ...)``, the inverse of
        :meth:`split_slots`."""
        array = np.asarray(array)
        if array.shape[:2] != (self.num_copies, self.slots_per_env):
            raise ValueError(
                f"expected leading dimensions (n_envs, slots_per_env)=({self.num_copies}, "
                f"{self.slots_per_env}), got {array.shape}"
            )
        return array.reshape(self.num_envs, *array.shape[2:])

    def slot_agent(self, slot: int) -> tuple[int, str | None]:
        """``(copy index, agent name)`` of a slot (name None in the centralized view)."""
        if not 0 <= slot < self.num_envs:
            raise ValueError(f"slot must be in [0, {self.num_envs - 1}], got {slot}")
        return self.view.slot_agent(slot)

    # -- seeding and options -------------------------------------------------------------------
    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seed the batch generator with ``seed`` at the next ``reset()``.

        :param seed: integer >= 0; ``None`` draws one from ``np.random`` (as SB3's VecEnvs do,
            so ``set_random_seed`` makes it reproducible).
        :return: the seed, once per slot (every slot draws from that one generator).
        """
        self._pending_seed = _check_seed(seed)
        return [self._pending_seed] * self.num_envs

    def set_options(self, options: list[dict] | dict | None = None) -> None:
        """Reset options for the next ``reset()``: a dict, ``n_envs`` dicts or ``num_envs``."""
        if options is None or isinstance(options, dict):
            self._pending_options = deepcopy(options) or None
            return
        if isinstance(options, str | bytes) or not isinstance(options, Sequence):
            raise TypeError(
                f"options must be None, a dict or a list of n_envs={self.num_copies} or "
                f"num_envs={self.num_envs} dicts, got {describe(options)}"
            )
        options = list(options)
        not_dicts = [i for i, option in enumerate(options) if not isinstance(option, dict | None)]
        if not_dicts:
            raise TypeError(
                f"options must be dicts (or None), got {describe(options[not_dicts[0]])} at "
                f"index {not_dicts[0]}"
            )
        if len(options) == self.num_copies:
            per_copy = options
        elif len(options) == self.num_envs:
            per_copy = options[:: self.slots_per_env]
        else:
            raise ValueError(
                f"options must be a dict or a list of n_envs={self.num_copies} or "
                f"num_envs={self.num_envs} dicts, got a list of {len(options)}"
            )
        per_copy = [option or {} for option in per_copy]
        merged: dict[str, Any] = {}
        for key in sorted(set().union(*per_copy)):
            given = sum(key in option for option in per_copy)
            if given != self.num_copies:
                raise ValueError(
                    f"reset option {key!r} is given for {given} of {self.num_copies} copies; "
                    "the copies reset together: give it for every copy or for none"
                )
            try:
                merged[key] = np.stack([np.asarray(option[key]) for option in per_copy])
            except ValueError as error:
                raise ValueError(
                    f"reset option {key!r} must have the same shape in every copy: {error}"
                ) from error
        self._pending_options = merged or None

    # -- reset and step ------------------------------------------------------------------------
    def reset(self) -> VecEnvObs:
        local = self.core.reset(seed=self._pending_seed, options=self._pending_options)
        if self._pending_seed is not None:
            self.view.seed(self._pending_seed)
        self._pending_seed = None
        self._pending_options = None
        self._start_episode()
        return self.view.observations(self.core, local)

    def _start_episode(self) -> None:
        self._episode_returns[:] = 0.0
        self._episode_length = 0
        self.reset_infos = self.view.reset_infos(self.core)
        if self._render_mode is not None:
            self._trail_m = [self.core.uav_positions_m.copy()]
            if self._render_mode == "human":
                self._render_copy(0)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = self._checked_actions(actions)

    def _checked_actions(self, actions: Any) -> np.ndarray:
        """The core's ``(B, N, 2)`` actions from slot actions, checked before any copy steps
        (a rejected step changes nothing): a ragged or misshapen input raises ValueError with
        the expected shape (naming the slot at fault when one is), values that are not real
        numbers (bool, complex, strings, None) TypeError, NaN/inf ValueError naming the slot,
        copy and agent."""
        expected = (
            f"shape {self._action_shape} (num_envs={self.num_envs} slots x "
            f"{self.action_space.shape})"
        )
        try:
            array = np.asarray(actions)
        except ValueError:  # a ragged sequence of slot actions
            self._raise_for_misshapen_slot(actions, expected)
            raise ValueError(f"actions must have {expected}, got a ragged sequence") from None
        if array.dtype.kind not in "fiu":
            if array.dtype == object:
                self._raise_for_misshapen_slot(actions, expected)
            raise TypeError(
                f"actions must be real numbers (floats or integers) of {expected}, got "
                f"dtype {array.dtype}"
            )
        if array.shape != self._action_shape:
            self._raise_for_misshapen_slot(actions, expected)
            raise ValueError(f"actions must have {expected}, got {array.shape}")
        joint = self.view.joint_actions(array)
        if not np.isfinite(joint).all():
            copy, uav = np.argwhere(~np.isfinite(joint).all(axis=-1))[0]
            raise ValueError(
                f"action of slot {self.view.slot_of(copy, uav)} (copy {copy}, "
                f"{self.possible_agents[uav]}) is not finite: {joint[copy, uav].tolist()}"
            )
        return joint

    def _raise_for_misshapen_slot(self, actions: Any, expected: str) -> None:
        """If ``actions`` holds ``num_envs`` slot actions, raise ValueError naming the first
        one whose shape is not the action space's (an error path: the loop is over slots)."""
        if isinstance(actions, np.ndarray) and actions.ndim == 0:
            return
        if not isinstance(actions, Sequence | np.ndarray) or len(actions) != self.num_envs:
            return
        slot_shape = self.action_space.shape
        for slot, action in enumerate(actions):
            try:
                shape = np.shape(action)
            except ValueError:
                shape = "a ragged sequence"
            if shape != slot_shape:
                copy, agent = self.view.slot_agent(slot)
                owner = f"copy {copy}" if agent is None else f"copy {copy}, {agent}"
                raise ValueError(
                    f"action of slot {slot} ({owner}) must have shape {slot_shape}, got "
                    f"{shape}; actions must have {expected}"
                )

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("step_wait() called without step_async()")
        actions, self._actions = self._actions, None
        core, view = self.core, self.view
        local, team, truncated, info = core.step(actions)
        observations = view.observations(core, local)
        rewards = view.rewards(team, info["agent_reward"])
        infos = view.infos(team, info)
        self._episode_returns += rewards
        self._episode_length += 1
        if self._render_mode is not None:
            self._trail_m.append(core.uav_positions_m.copy())
            if self._render_mode == "human":
                self._render_copy(0)
        if not truncated[0]:
            return observations, rewards, np.zeros(self.num_envs, dtype=bool), infos
        # Every copy ends here: record the episode, then reset them all.
        episode_t = round(time.time() - self._t_start, 6)
        returns = self._episode_returns.tolist()
        for slot, info_s in enumerate(infos):
            info_s["terminal_observation"] = observations[slot]
            info_s["TimeLimit.truncated"] = True
            if self.monitor:
                info_s["episode"] = {"r": returns[slot], "l": self._episode_length, "t": episode_t}
        observations = view.observations(core, core.reset())
        self._start_episode()
        return observations, rewards, np.ones(self.num_envs, dtype=bool), infos

    # -- attributes and methods of the copies --------------------------------------------------
    def _slots(self, indices: VecEnvIndices) -> list[int]:
        slots = [int(slot) for slot in self._get_indices(indices)]
        bad = [slot for slot in slots if not 0 <= slot < self.num_envs]
        if bad:
            raise ValueError(f"slot indices {bad} outside [0, {self.num_envs - 1}]")
        return slots

    def _per_slot(self, indices: VecEnvIndices, call: Callable[[EnvCopy], Any]) -> list[Any]:
        """``call(copy)`` once per copy of the slots in ``indices``, repeated per slot."""
        slots = self._slots(indices)
        results: dict[int, Any] = {}
        for copy in sorted({slot // self.slots_per_env for slot in slots}):
            results[copy] = call(self._copies[copy])
        return [results[slot // self.slots_per_env] for slot in slots]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return self._per_slot(indices, lambda copy: getattr(copy, attr_name))

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        self._per_slot(indices, lambda copy: setattr(copy, attr_name, value))

    def env_method(
        self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs
    ) -> list[Any]:
        return self._per_slot(
            indices, lambda copy: getattr(copy, method_name)(*method_args, **method_kwargs)
        )

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        return [False] * len(self._slots(indices))

    # -- rendering -----------------------------------------------------------------------------
    def _render_copy(self, copy: int) -> np.ndarray | None:
        if self._render_mode is None:
            return None
        renderer = self._renderers.get(copy)
        if renderer is None:
            from sb3_uav.envs.uav_aoi.rendering import UAVAoIRenderer

            renderer = self._renderers[copy] = UAVAoIRenderer(self.config, self._render_mode)
        core = self.core
        return renderer.render(
            uav_positions_m=core.uav_positions_m[copy],
            sensor_positions_m=core.sensor_positions_m[copy],
            aoi_slots=core.aoi_slots[copy],
            trail_m=np.stack([positions[copy] for positions in self._trail_m])
            if self._trail_m
            else None,
            time_step=core.time_step,
        )

    def get_images(self) -> Sequence[np.ndarray | None]:
        if self._render_mode != "rgb_array":
            warnings.warn(
                f"the render mode is {self._render_mode!r}, so there are no images; "
                "build the env with render_mode='rgb_array'",
                stacklevel=2,
            )
            return [None] * self.num_envs
        frames = [self._render_copy(copy) for copy in range(self.num_copies)]
        return [frames[slot // self.slots_per_env] for slot in range(self.num_envs)]

    def render(self, mode: str | None = None) -> np.ndarray | None:
        if self._render_mode == "rgb_array" and mode in (None, "rgb_array"):
            # One frame per copy: the slots of a copy show the same scene.
            return tile_images([self._render_copy(copy) for copy in range(self.num_copies)])
        if self._render_mode == "human" and mode in (None, "human"):
            self._render_copy(0)
            return None
        return super().render(mode)

    def close(self) -> None:
        for renderer in self._renderers.values():
            renderer.close()
        self._renderers.clear()


def _resolve_view(view: str | SlotView, config: UAVAoIConfig) -> SlotView:
    if isinstance(view, SlotView):
        if view.config != config:
            raise ValueError("the SlotView was built for another scenario than the env's config")
        return view
    if view not in VIEWS:
        raise ValueError(f"view must be one of {sorted(VIEWS)} or a SlotView, got {view!r}")
    return VIEWS[view](config)


def _read_only(array: np.ndarray) -> np.ndarray:
    view = array.copy()
    view.flags.writeable = False
    return view


def _check_seed(seed: Any) -> int:
    """``seed`` as an int (>= 0); ``None`` draws one from the global ``np.random``, as SB3's
    ``VecEnv.seed`` does, so SB3's ``set_random_seed`` makes it reproducible."""
    if seed is None:
        seed = int(np.random.randint(0, np.iinfo(np.uint32).max, dtype=np.uint32))  # noqa: NPY002
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise ValueError(f"seed must be None or an integer >= 0, got {seed!r}")
    return int(seed)


def _check_count(name: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")


# -- factories ---------------------------------------------------------------------------------


def make_uav_vec_env(
    config: UAVAoIConfig | None = None,
    n_envs: int = 1,
    seed: int | None = None,
    pettingzoo_wrapper: Callable[[ParallelEnv], ParallelEnv] | None = None,
    monitor: bool = True,
    render_mode: str | None = None,
    **overrides: Any,
) -> VecEnv:
    """SB3 VecEnv over ``n_envs`` copies of the scenario, one slot per (copy, UAV).

    ``num_envs == n_envs * config.num_uavs``; slot ``s`` is UAV ``s % N`` of copy ``s // N``;
    each slot gets the reward its UAV is trained on (``config.reward_mode``) and
    ``info["team_reward"]``; episodes end by truncation after ``episode_length`` steps
    (``info["TimeLimit.truncated"]`` is True there). This is the native :class:`UAVVecEnv`
    with the ``"local"`` view.

    :param config: the scenario (``None``: the defaults).
    :param n_envs: number of env copies (>= 1).
    :param seed: seed of the batch generator at the first reset (copies draw different
        layouts from it); SB3's ``model.set_random_seed``/``VecEnv.seed`` reschedule it.
        ``None``: drawn from ``np.random``.
    :param pettingzoo_wrapper: applied to a ``uav_aoi_v0`` ParallelEnv, which then goes
        through the generic SuperSuit bridge (:func:`sb3_uav.pettingzoo_vec_env`: copy i
        seeded with ``seed + i``, about 20x slower); it must keep equal spaces for all agents.
    :param monitor: add ``info["episode"]`` (``r`` = the episode's sum of the slot's rewards,
        ``l`` its length) at each episode's end so ``model.ep_info_buffer`` fills (with a
        ``pettingzoo_wrapper``: SB3's ``VecMonitor`` around the bridge).
    :param render_mode: ``None``, ``"rgb_array"`` or ``"human"``.
    :param overrides: UAVAoIConfig fields to change, e.g. ``num_uavs=3``.
    """
    _check_count("n_envs", n_envs)
    config = resolve_config(config, overrides)
    if pettingzoo_wrapper is not None:
        from sb3_uav.pettingzoo_bridge import pettingzoo_vec_env

        parallel_env = pettingzoo_wrapper(uav_aoi_v0.parallel_env(config, render_mode=render_mode))
        return pettingzoo_vec_env(parallel_env, n_envs=n_envs, seed=seed, monitor=monitor)
    return UAVVecEnv(config, n_envs, "local", seed=seed, monitor=monitor, render_mode=render_mode)


def make_cadtc_vec_env(
    config: UAVAoIConfig | None = None,
    n_envs: int = 1,
    seed: int | None = None,
    monitor: bool = True,
    render_mode: str | None = None,
    message_channel: MessageChannel | None = None,
    **overrides: Any,
) -> UAVVecEnv:
    """:func:`make_uav_vec_env` with every slot's joint observation (own + neighbours'), the
    input of the CADTC policies: the native :class:`UAVVecEnv` with the ``"joint"`` view.

    :param config: the scenario (``None``: the defaults).
    :param n_envs: number of env copies (>= 1).
    :param seed: seed of the batch generator at the first reset (and of the message
        channel's).
    :param message_channel: lost, late or noisy neighbour messages (:class:`JointView`).
    :param monitor: add ``info["episode"]`` at each episode's end.
    :param render_mode: ``None``, ``"rgb_array"`` or ``"human"``.
    :param overrides: UAVAoIConfig fields to change.
    """
    _check_count("n_envs", n_envs)
    config = resolve_config(config, overrides)
    view = JointView(config, message_channel)
    return UAVVecEnv(config, n_envs, view, seed=seed, monitor=monitor, render_mode=render_mode)


def make_centralized_vec_env(
    config: UAVAoIConfig | None = None,
    n_envs: int = 1,
    seed: int | None = None,
    monitor: bool = True,
    render_mode: str | None = None,
    **overrides: Any,
) -> UAVVecEnv:
    """SB3 VecEnv of ``n_envs`` copies of the centralized env, one slot per copy (MADDPG).

    Each slot's observation is the joint ``(N, d)`` (row n = UAV n's local observation), its
    action the joint ``(N, 2)`` and its reward the team reward; ``info`` holds arrays over the
    UAVs, as ``sb3_uav.envs.UAVAoICentralizedEnv`` gives them. Episodes end by truncation
    (``info["TimeLimit.truncated"]`` is True there, so SB3 bootstraps). The native
    :class:`UAVVecEnv` with the ``"centralized"`` view.

    :param config: the scenario (``None``: the defaults).
    :param n_envs: number of env copies (>= 1).
    :param seed: seed of the batch generator at the first reset (copies draw different
        layouts from it); ``None``: drawn from ``np.random``.
    :param monitor: add ``info["episode"]`` at each episode's end so ``model.ep_info_buffer``
        fills.
    :param render_mode: ``None``, ``"rgb_array"`` or ``"human"``.
    :param overrides: UAVAoIConfig fields to change, e.g. ``num_uavs=3``.
    """
    _check_count("n_envs", n_envs)
    config = resolve_config(config, overrides)
    return UAVVecEnv(
        config, n_envs, "centralized", seed=seed, monitor=monitor, render_mode=render_mode
    )


def __getattr__(name: str) -> Any:
    # The SuperSuit bridge used to live here: import it on first use only (it loads SuperSuit).
    if name in ("AgentSlotVecEnv", "pettingzoo_vec_env"):
        from sb3_uav import pettingzoo_bridge

        return getattr(pettingzoo_bridge, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
