"""The generic PettingZoo -> SB3 parameter-sharing bridge: one VecEnv slot per (copy, agent).

Any PettingZoo ``ParallelEnv`` with N agents of equal spaces, copied ``n_envs`` times, becomes
an SB3 ``VecEnv`` with ``num_envs = n_envs * N`` slots, so one SB3 policy (TD3, DDPG, SAC,
PPO...) acts for every agent with shared parameters: :func:`pettingzoo_vec_env`, also
reachable as ``sb3_uav.pettingzoo_vec_env``. The conversion goes through SuperSuit
(``pettingzoo_env_to_vec_env_v1`` then ``concat_vec_envs_v1(..., base_class="stable_baselines3")``)
and :class:`AgentSlotVecEnv` is the one layer that repairs what SuperSuit 3.11 gets wrong
(each fix is listed in its docstring).

Slots are ordered env-copy-major: slot ``s`` is agent ``s % N`` of copy ``s // N``, so an array
``(n_envs * N, ...)`` reshapes to ``(n_envs, N, ...)`` with :meth:`AgentSlotVecEnv.split_slots`.

For the UAV scenario itself use the native :class:`sb3_uav.vec_env.UAVVecEnv`
(``make_uav_vec_env``), which steps every copy in one call of the batched core; on
``uav_aoi_v0`` this bridge gives the same transitions (``tests/test_vec_env.py``), copy i
being the native env seeded with ``seed + i``.
"""

from __future__ import annotations

from collections.abc import Sequence
from copy import deepcopy
from typing import Any

import numpy as np
import supersuit as ss
from pettingzoo import ParallelEnv
from pettingzoo.utils.wrappers import BaseParallelWrapper
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper, VecMonitor
from stable_baselines3.common.vec_env.base_vec_env import (
    VecEnvIndices,
    VecEnvObs,
    VecEnvStepReturn,
    tile_images,
)

from sb3_uav.envs.validation import check_positive_int

from .slots import CopySlots, vec_env_seed

__all__ = ["AgentSlotVecEnv", "pettingzoo_vec_env"]


class _AutoResetGuard(BaseParallelWrapper):
    """Protects the end of an episode from SuperSuit's auto-reset, which runs inside ``step``.

    SuperSuit's ``MarkovVectorEnv`` stores the last observations as ``terminal_observation``
    and then resets at once, so (1) observations that are views of a buffer the wrapped env
    reuses would already hold the next episode, and (2) the reset infos are merged over the
    last step's infos, so a key in both (``mean_aoi`` here) reports the new episode's value.
    This wrapper copies the observations of the step that ends the episode, returns empty
    reset infos to SuperSuit and keeps the real ones in ``last_reset_infos`` for
    :class:`AgentSlotVecEnv` to put in ``reset_infos``, where SB3's own VecEnvs put them.
    """

    def __init__(self, env: ParallelEnv) -> None:
        super().__init__(env)
        self.last_reset_infos: dict[str, dict[str, Any]] = {}

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, dict[str, Any]]]:
        observations, infos = self.env.reset(seed=seed, options=options)
        self.last_reset_infos = infos
        return observations, {agent: {} for agent in infos}

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        observations, rewards, terminations, truncations, infos = self.env.step(actions)
        # SuperSuit's own test for "the episode is over, reset now".
        ended = np.fromiter(terminations.values(), bool) | np.fromiter(truncations.values(), bool)
        if ended.all():
            observations = {agent: deepcopy(obs) for agent, obs in observations.items()}
        return observations, rewards, terminations, truncations, infos


class AgentSlotVecEnv(CopySlots, VecEnvWrapper):
    """SB3 VecEnv with one slot per (copy, agent) of a PettingZoo ParallelEnv, via SuperSuit.

    ``num_envs == n_envs * N``; slot ``s`` is agent ``possible_agents[s % N]`` of copy
    ``s // N`` (SuperSuit concatenates copies, each listing its agents in order). It wraps
    SuperSuit 3.11's ``SB3VecEnvWrapper`` and fixes, in this one layer:

    (a) **Seeding.** SB3 calls ``VecEnv.seed``, which SuperSuit forwards to a ``ConcatVecEnv``
        that has no ``seed`` (``TD3(..., seed=0)`` crashes), and its ``reset`` drops seeds.
        Here ``seed(s)`` schedules seed ``s + i`` for copy i, used at the next ``reset()``
        only (SB3's convention since gym 0.26), so seeding then resetting reproduces.
    (b) **Identical copies.** SuperSuit's copies are cloudpickle clones sharing one RNG state,
        so unseeded they produce the same data. The constructor always schedules seeds (a
        random base drawn from ``np.random``, as SB3 does, when ``seed`` is None), so copies
        differ from the first reset on, and auto-resets continue each copy's own RNG.
    (c) **Truncation.** SuperSuit's ``step_wait`` merges truncation into ``dones`` and never
        sets ``info["TimeLimit.truncated"]``, so SB3 does not bootstrap at the time limit.
        Here ``step_wait`` reads terminations and truncations from the ``ConcatVecEnv`` beneath
        and sets ``TimeLimit.truncated = truncated and not terminated`` on every done slot.
        ``info["terminal_observation"]`` (SuperSuit's: the last observation of the episode,
        before the auto-reset) is copied before that reset, so a wrapper that reuses its
        observation buffers cannot overwrite it; reset infos go to ``reset_infos`` instead of
        overwriting the last step's infos (both done by ``_AutoResetGuard``).
    (d) **Attributes.** SuperSuit's ``get_attr``/``set_attr``/``env_method`` fail and
        ``env_is_wrapped`` always answers False. Here they act on the ParallelEnv of each
        slot's copy (the one passed in, wrappers included; wrapper attributes forward to the
        base env), once per copy, the result repeated for each of its N slots; an unknown
        attribute raises ``AttributeError`` (so ``has_attr`` answers False).
        ``env_is_wrapped(cls)`` is True for a slot whose copy's wrapper chain holds a ``cls``.
    (e) Episode statistics come from SB3's ``VecMonitor`` around this env (see
        :func:`pettingzoo_vec_env`); each slot is its own monitored episode. ``unwrapped`` is
        this env (SuperSuit's answers a gymnasium VectorEnv), so ``venv.unwrapped.reset_infos``
        and the slot helpers are reachable through such wrappers.

    ``set_options`` takes a dict (every copy), a list of ``n_envs`` dicts (one per copy) or
    SB3's list of ``num_envs`` dicts (copy i then uses slot ``i * N``'s); like seeds, options
    apply to the next ``reset()`` only. ``render()`` tiles one frame per copy.

    :param parallel_env: the ParallelEnv to copy (every agent with the same spaces, no agent
        leaving before the others).
    :param n_envs: number of independent copies (>= 1).
    :param seed: base seed: copy i is reset with ``seed + i`` at the first ``reset()``;
        ``None`` draws the base from ``np.random``.
    """

    def __init__(self, parallel_env: ParallelEnv, n_envs: int = 1, seed: int | None = None):
        check_positive_int(n_envs, "n_envs")
        if not isinstance(parallel_env, ParallelEnv):
            raise ValueError(
                f"parallel_env must be a PettingZoo ParallelEnv, got {type(parallel_env).__name__}"
            )
        if not parallel_env.possible_agents:
            raise ValueError("parallel_env has no possible_agents")
        try:
            markov = ss.pettingzoo_env_to_vec_env_v1(_AutoResetGuard(parallel_env))
        except AssertionError as error:
            raise ValueError(f"SuperSuit cannot vectorise this ParallelEnv: {error}") from error
        supersuit_venv = ss.concat_vec_envs_v1(
            markov, int(n_envs), num_cpus=0, base_class="stable_baselines3"
        )
        # SuperSuit's gymnasium-style ConcatVecEnv under its SB3 wrapper: the only place that
        # still has seeds, options and the termination/truncation split.
        self._concat = supersuit_venv.venv
        self._copies: list[_AutoResetGuard] = [
            markov_copy.par_env for markov_copy in self._concat.vec_envs
        ]
        self.possible_agents: list[str] = list(parallel_env.possible_agents)
        self.num_copies = int(n_envs)
        self.slots_per_env = len(self.possible_agents)
        self._copy_seeds: list[int | None] = [None] * self.num_copies
        self._copy_options: list[dict[str, Any]] = [{} for _ in range(self.num_copies)]
        super().__init__(supersuit_venv)
        self.seed(seed)

    @property
    def unwrapped(self) -> AgentSlotVecEnv:
        """This env: SuperSuit's SB3 wrapper beneath is a base VecEnv in all but name, and its
        own ``unwrapped`` is a gymnasium VectorEnv. ``venv.unwrapped.reset_infos`` thus reaches
        the reset infos through SB3 wrappers such as ``VecMonitor``, which keep their own."""
        return self

    # -- slot bookkeeping ----------------------------------------------------------------------
    def slot_agent(self, slot: int) -> tuple[int, str]:
        """``(copy index, agent name)`` of a slot."""
        if not 0 <= slot < self.num_envs:
            raise ValueError(f"slot must be in [0, {self.num_envs - 1}], got {slot}")
        copy, agent = divmod(int(slot), self.slots_per_env)
        return copy, self.possible_agents[agent]

    # -- seeding and options (fixes a, b) --------------------------------------------------------
    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Schedule seed ``seed + i`` for copy i at the next ``reset()``.

        :param seed: base seed (integer >= 0); ``None`` draws one from ``np.random``.
        :return: the seed of each slot (the seed of its copy).
        """
        seed = vec_env_seed(seed)
        self._copy_seeds = [seed + i for i in range(self.num_copies)]
        return [self._copy_seeds[s // self.slots_per_env] for s in range(self.num_envs)]

    def set_options(self, options: list[dict] | dict | None = None) -> None:
        """Reset options for the next ``reset()``: a dict, ``n_envs`` dicts or ``num_envs``."""
        if options is None or isinstance(options, dict):
            per_copy = [deepcopy(options or {}) for _ in range(self.num_copies)]
        elif len(options) == self.num_copies:
            per_copy = deepcopy(list(options))
        elif len(options) == self.num_envs:
            per_copy = deepcopy(list(options[:: self.slots_per_env]))
        else:
            raise ValueError(
                f"options must be a dict or a list of n_envs={self.num_copies} or "
                f"num_envs={self.num_envs} dicts, got a list of {len(options)}"
            )
        self._copy_options = [option or {} for option in per_copy]

    def reset(self) -> VecEnvObs:
        observations = [
            markov_copy.reset(seed=seed, options=options or None)[0]
            for markov_copy, seed, options in zip(
                self._concat.vec_envs, self._copy_seeds, self._copy_options, strict=True
            )
        ]
        self._copy_seeds = [None] * self.num_copies
        self._copy_options = [{} for _ in range(self.num_copies)]
        self.reset_infos = [
            copy.last_reset_infos.get(agent, {})
            for copy in self._copies
            for agent in self.possible_agents
        ]
        return self._concat.concat_obs(observations)

    # -- stepping (fix c) ----------------------------------------------------------------------
    def step_wait(self) -> VecEnvStepReturn:
        observations, rewards, terminations, truncations, infos = self._concat.step_wait()
        terminated = np.asarray(terminations, dtype=bool)
        truncated = np.asarray(truncations, dtype=bool)
        dones = terminated | truncated
        # Only the slots that finished an episode need their infos touched.
        for slot in np.flatnonzero(dones):
            info = infos[slot]
            info["TimeLimit.truncated"] = bool(truncated[slot] and not terminated[slot])
            copy, agent = self.slot_agent(int(slot))
            self.reset_infos[slot] = self._copies[copy].last_reset_infos.get(agent, {})
        return observations, rewards, dones, infos

    # -- attributes and methods of the copies (fix d) --------------------------------------------
    def _user_env(self, copy: int) -> ParallelEnv:
        return self._copies[copy].env

    def _copies_of(self, indices: VecEnvIndices) -> tuple[list[int], list[int]]:
        slots = [int(s) for s in self._get_indices(indices)]
        bad = [s for s in slots if not 0 <= s < self.num_envs]
        if bad:
            raise ValueError(f"slot indices {bad} outside [0, {self.num_envs - 1}]")
        return slots, sorted({s // self.slots_per_env for s in slots})

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        slots, copies = self._copies_of(indices)
        values = {copy: getattr(self._user_env(copy), attr_name) for copy in copies}
        return [values[s // self.slots_per_env] for s in slots]

    def has_attr(self, attr_name: str) -> bool:
        return VecEnv.has_attr(self, attr_name)

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        for copy in self._copies_of(indices)[1]:
            setattr(self._user_env(copy), attr_name, value)

    def env_method(
        self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs
    ) -> list[Any]:
        slots, copies = self._copies_of(indices)
        results = {
            copy: getattr(self._user_env(copy), method_name)(*method_args, **method_kwargs)
            for copy in copies
        }
        return [results[s // self.slots_per_env] for s in slots]

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        slots, copies = self._copies_of(indices)
        wrapped = {copy: _chain_has(self._user_env(copy), wrapper_class) for copy in copies}
        return [wrapped[s // self.slots_per_env] for s in slots]

    # -- rendering -----------------------------------------------------------------------------
    def get_images(self) -> Sequence[np.ndarray | None]:
        frames = [copy.render() for copy in self._copies]
        return [frames[s // self.slots_per_env] for s in range(self.num_envs)]

    def render(self, mode: str | None = None) -> np.ndarray | None:
        if self.render_mode == "rgb_array" and mode in (None, "rgb_array"):
            # One frame per copy: the N slots of a copy show the same scene.
            return tile_images([copy.render() for copy in self._copies])
        return VecEnv.render(self, mode)


def _chain_has(env: Any, wrapper_class: type) -> bool:
    """Whether ``env`` or an env it wraps (through ``.env``) is a ``wrapper_class``."""
    while env is not None:
        if isinstance(env, wrapper_class):
            return True
        env = vars(env).get("env")
    return False


def pettingzoo_vec_env(
    parallel_env: ParallelEnv, n_envs: int = 1, seed: int | None = None, monitor: bool = True
) -> VecEnv:
    """SB3 VecEnv with one slot per (copy, agent) of ``n_envs`` copies of ``parallel_env``.

    The agents share one policy (parameter sharing): slot ``s`` is agent
    ``possible_agents[s % N]`` of copy ``s // N`` and gets that agent's observation, reward and
    infos; at the end of an episode ``infos[s]`` has ``terminal_observation`` and
    ``TimeLimit.truncated`` (True when truncated, not terminated). See :class:`AgentSlotVecEnv`.

    :param parallel_env: the ParallelEnv to copy (every agent with the same spaces, no agent
        leaving before the others); its copies are cloudpickle clones.
    :param n_envs: number of independent copies (>= 1).
    :param seed: base seed: copy i is reset with ``seed + i`` at the first ``reset()``;
        ``None`` draws the base from ``np.random``.
    :param monitor: wrap in SB3's ``VecMonitor`` so ``model.ep_info_buffer`` fills (each slot
        is one monitored episode: ``r`` is the sum of that agent's rewards).
    """
    venv: VecEnv = AgentSlotVecEnv(parallel_env, n_envs=n_envs, seed=seed)
    return VecMonitor(venv) if monitor else venv
