"""PettingZoo ParallelEnv view of the batched core (B = 1), agents ``uav_0 ... uav_{N-1}``."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from ..batch import UAVAoIBatch
from ..config import UAVAoIConfig
from ..observation import global_state_size
from ..validation import FLOAT_MAX, REAL_KINDS, describe, real_array

if TYPE_CHECKING:
    from .rendering import UAVAoIRenderer


def resolve_config(config: UAVAoIConfig | None, overrides: dict[str, Any]) -> UAVAoIConfig:
    """``config`` (or the defaults) with keyword ``overrides`` applied and validated."""
    base = config if config is not None else UAVAoIConfig()
    if not isinstance(base, UAVAoIConfig):
        raise ValueError(f"config must be a UAVAoIConfig or None, got {type(base).__name__}")
    return base.replace(**overrides) if overrides else base


class UAVAoIParallelEnv(ParallelEnv):
    """Cooperative multi-UAV data collection minimising AoI and propulsion energy.

    Every agent receives the team reward (or, with ``reward_mode="difference"``, its own
    difference reward; ``infos[agent]["team_reward"]`` always holds the team reward); episodes
    end by truncation after
    ``config.episode_length`` slots and never terminate.

    :param config: the scenario (``None``: the paper's defaults).
    :param render_mode: ``None``, ``"rgb_array"`` or ``"human"``.
    :param overrides: UAVAoIConfig fields to change, e.g. ``num_uavs=3``.
    """

    metadata: dict[str, Any] = {
        "name": "uav_aoi_v0",
        "render_modes": ["human", "rgb_array"],
        "render_fps": 4,
    }

    def __init__(
        self,
        config: UAVAoIConfig | None = None,
        render_mode: str | None = None,
        **overrides: Any,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, "
                f"got {render_mode!r}"
            )
        self._core = UAVAoIBatch(resolve_config(config, overrides), num_envs=1)
        self.render_mode = render_mode
        self.possible_agents = [f"uav_{n}" for n in range(self.config.num_uavs)]
        self.agents: list[str] = []
        self._observation_space = spaces.Box(
            self._core.observation_low, self._core.observation_high, dtype=np.float32
        )
        self._action_space = spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
        self._state_space = spaces.Box(
            0.0, 1.0, (global_state_size(self.config),), dtype=np.float32
        )
        self._trail_m: list[np.ndarray] = []
        self._renderer: UAVAoIRenderer | None = None

    # -- spaces (cached: the same object for every agent and call) ----------------------------
    def observation_space(self, agent: str) -> spaces.Box:
        self._check_agent(agent)
        return self._observation_space

    def action_space(self, agent: str) -> spaces.Box:
        self._check_agent(agent)
        return self._action_space

    @property
    def state_space(self) -> spaces.Box:
        """The space of :meth:`state` (every entry in [0, 1]), as PettingZoo's ``state_test``
        expects of an env with a global state."""
        return self._state_space

    def _check_agent(self, agent: str) -> None:
        if agent not in self.possible_agents:
            raise ValueError(f"unknown agent {agent!r}; agents are {self.possible_agents}")

    # -- read-only state -----------------------------------------------------------------------
    @property
    def config(self) -> UAVAoIConfig:
        """The UAVAoIConfig in force."""
        return self._core.config

    @property
    def np_random(self) -> np.random.Generator:
        return self._core.np_random

    @property
    def core(self) -> UAVAoIBatch:
        """The batched simulator (B = 1) this env is a view of."""
        return self._core

    @property
    def uav_positions(self) -> np.ndarray:
        """UAV positions ``(N, 2)`` in metres (read-only copy)."""
        return _read_only(self._core.uav_positions_m[0])

    @property
    def sensor_positions(self) -> np.ndarray:
        """SN positions ``(K, 2)`` in metres (read-only copy)."""
        return _read_only(self._core.sensor_positions_m[0])

    @property
    def aoi(self) -> np.ndarray:
        """Current AoI of every SN ``(K,)`` in slots (read-only copy)."""
        return _read_only(self._core.aoi_slots[0])

    @property
    def remaining_bits(self) -> np.ndarray:
        """Data left to upload in each SN's buffer ``(K,)`` in bits (read-only copy)."""
        return _read_only(self._core.remaining_bits[0])

    # -- API -----------------------------------------------------------------------------------
    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
        obs = self._core.reset(seed=seed, options=options)[0]
        self.agents = list(self.possible_agents)
        self._trail_m = [self._core.uav_positions_m[0].copy()]
        aoi_mean = float(self._core.aoi_slots[0].mean())
        infos = {agent: {"mean_aoi": aoi_mean} for agent in self.agents}
        if self.render_mode == "human":
            self.render()
        return {agent: obs[n] for n, agent in enumerate(self.agents)}, infos

    def step(self, actions: dict[str, np.ndarray]) -> tuple[dict, dict, dict, dict, dict]:
        """One slot for every agent.

        :param actions: a dict mapping each agent in ``self.agents`` to its normalised
            velocity of shape ``(2,)`` (real, finite; one outside the unit disc is projected).
            A missing or unknown agent, a misshapen or non-finite action raises ValueError, an
            action that is not real numbers (bool, complex, strings, None) or actions that
            are not a dict TypeError, each naming the agent and what was expected; a rejected
            step changes nothing. ``step_joint`` takes one ``(N, 2)`` array instead.
        """
        agents = self.agents
        obs, reward, done, info = self.step_joint(self.stack_actions(actions))
        # One conversion per array (tolist gives Python floats, bools and ints), then the
        # dicts: indexing a numpy array element by element costs far more per value.
        mean_aoi = float(info["mean_aoi"])
        active_sensors = int(np.count_nonzero(info["active"]))
        per_agent = zip(
            agents,
            info["energy"].tolist(),
            info["collided"].tolist(),
            info["served"].tolist(),
            strict=True,
        )
        agent_infos = {
            agent: {
                "mean_aoi": mean_aoi,
                "energy": energy,
                "collided": collided,
                "served": served,
                "active_sensors": active_sensors,
                "team_reward": reward,
            }
            for agent, energy, collided, served in per_agent
        }
        return (
            dict(zip(agents, obs, strict=True)),
            # The team reward, or each UAV's difference reward (config.reward_mode).
            dict(zip(agents, info["agent_reward"].tolist(), strict=True)),
            dict.fromkeys(agents, False),
            dict.fromkeys(agents, done),
            agent_infos,
        )

    def step_joint(
        self, joint_actions: np.ndarray
    ) -> tuple[np.ndarray, float, bool, dict[str, np.ndarray]]:
        """Step with all actions as one ``(N, 2)`` array (the centralized view's entry point).

        :return: ``(observations (N, obs_dim), team reward, truncated, info)`` where ``info``
            holds the core's arrays for this env (``aoi`` (K,), ``energy`` (N,), ...).
        :raises TypeError: the actions are not real numbers (bool, complex, strings, None).
        :raises ValueError: another shape than ``(N, 2)``, or NaN/inf (naming the agent).
            A rejected step changes nothing.
        """
        if not self.agents:
            raise RuntimeError("step() called on a finished episode; call reset() first")
        joint_actions = real_array(joint_actions, "joint action", (self.config.num_uavs, 2))
        # The core's check, done here once so the message names the agent: one reduction
        # finds NaN/inf (the comparison fails for them) and the peak the projection reuses.
        peak = float(np.abs(joint_actions).max())
        if not peak <= FLOAT_MAX:
            not_finite = ~np.isfinite(joint_actions).all(axis=-1)
            agent = self.possible_agents[int(np.argmax(not_finite))]
            raise ValueError(
                f"action of {agent} is not finite: {joint_actions[np.argmax(not_finite)].tolist()}"
            )
        obs, rewards, truncated, info = self._core._step(joint_actions[None], peak)
        if self.render_mode is not None:
            # The trail is drawn by render() only.
            self._trail_m.append(self._core.uav_positions_m[0].copy())
        done = bool(truncated[0])
        if done:
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return obs[0], float(rewards[0]), done, {key: value[0] for key, value in info.items()}

    def stack_actions(self, actions: dict[str, np.ndarray]) -> np.ndarray:
        """The per-agent dict as one ``(N, 2)`` array; a missing, unknown or misshapen action
        raises ValueError naming the agent, an action that is not real numbers TypeError
        (finiteness is checked by ``step_joint``)."""
        if not self.agents:
            raise RuntimeError("step() called on a finished episode; call reset() first")
        if not isinstance(actions, Mapping):
            hint = " (step_joint() takes one (N, 2) array)" if hasattr(actions, "shape") else ""
            raise TypeError(
                "actions must be a dict mapping each agent in env.agents to its action of "
                f"shape (2,), got {describe(actions)}{hint}"
            )
        missing = [agent for agent in self.agents if agent not in actions]
        if missing:
            raise ValueError(
                f"missing actions for agents {missing}: give one action of shape (2,) per "
                f"agent in env.agents"
            )
        extra = [key for key in actions if key not in self.agents]
        if extra:
            raise ValueError(
                f"actions given for unknown or finished agents {extra}; agents are {self.agents}"
            )
        joint = np.empty((self.config.num_uavs, 2), dtype=np.float64)
        for n, agent in enumerate(self.agents):
            action = actions[agent]
            # The common case, a float or integer array of shape (2,), needs no conversion
            # first (what real_array would accept and return as float64 anyway).
            if not (
                type(action) is np.ndarray
                and action.shape == (2,)
                and action.dtype.kind in REAL_KINDS
            ):
                action = real_array(action, f"action of {agent}", (2,))
            joint[n] = action
        return joint

    def check_action(self, agent: str, action: Any) -> np.ndarray:
        """One agent's action, checked as ``step`` checks it: shape ``(2,)``, real, finite.

        The AEC view calls it in each agent's own ``step``, so a bad action is refused when
        it is given, not when the last agent acts.

        :return: the action as float64.
        :raises TypeError: not real numbers; :raises ValueError: another shape, or not finite.
        """
        self._check_agent(agent)
        action = real_array(action, f"action of {agent}", (2,))
        if not np.isfinite(action).all():
            raise ValueError(f"action of {agent} is not finite: {action.tolist()}")
        return action

    def state(self) -> np.ndarray:
        """Global state (``sb3_uav.envs.observation.global_states``): every UAV's and SN's
        position over the area size, the scaled AoIs and the undelivered share of each SN's
        packet."""
        return self._core.states()[0]

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            return None
        if self._renderer is None:
            from .rendering import UAVAoIRenderer

            self._renderer = UAVAoIRenderer(self.config, self.render_mode)
        return self._renderer.render(
            uav_positions_m=self._core.uav_positions_m[0],
            sensor_positions_m=self._core.sensor_positions_m[0],
            aoi_slots=self._core.aoi_slots[0],
            trail_m=np.stack(self._trail_m) if self._trail_m else None,
            time_step=self._core.time_step,
        )

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def _read_only(array: np.ndarray) -> np.ndarray:
    view = array.copy()
    view.flags.writeable = False
    return view
