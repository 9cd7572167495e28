"""The native SB3 VecEnv over the batched core: one ``UAVAoIBatch`` steps every env copy."""

from __future__ import annotations

import time
import warnings
from collections.abc import Sequence
from copy import deepcopy
from typing import TYPE_CHECKING, Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import (
    VecEnvIndices,
    VecEnvObs,
    VecEnvStepReturn,
    tile_images,
)

from sb3_uav.envs import UAVAoIBatch, UAVAoIConfig
from sb3_uav.envs.uav_aoi.uav_aoi import UAVAoIParallelEnv
from sb3_uav.envs.validation import check_positive_int, describe

from .slots import CopySlots, vec_env_seed
from .views import VIEWS, SlotView

if TYPE_CHECKING:
    from collections.abc import Callable

    from sb3_uav.envs.uav_aoi.rendering import UAVAoIRenderer

__all__ = ["EnvCopy", "UAVVecEnv"]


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
        """Global state, as ``UAVAoIParallelEnv.state`` (``UAVAoIBatch.states``)."""
        return self.core.states()[self.index]

    def render(self) -> np.ndarray | None:
        """Draw this copy (``envs/uav_aoi/rendering.py``): an RGB frame in ``rgb_array`` mode,
        a window in ``human`` mode (None), nothing without a render mode."""
        return self._venv._render_copy(self.index)


class UAVVecEnv(CopySlots, VecEnv):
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
        check_positive_int(n_envs, "n_envs")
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
        self._action_shape = (self.num_envs, *self.view.action_space.shape)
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
        self._pending_seed = vec_env_seed(seed)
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
            frames = []
            for copy in range(self.num_copies):
                frame = self._render_copy(copy)
                assert frame is not None  # an rgb_array renderer returns a frame
                frames.append(frame)
            return tile_images(frames)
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
        # The same object in the common case (the view was built for this config): no
        # field-by-field comparison then.
        if view.config is not config and view.config != config:
            raise ValueError("the SlotView was built for another scenario than the env's config")
        return view
    if view not in VIEWS:
        raise ValueError(f"view must be one of {sorted(VIEWS)} or a SlotView, got {view!r}")
    return VIEWS[view](config)


def _read_only(array: np.ndarray) -> np.ndarray:
    view = array.copy()
    view.flags.writeable = False
    return view
