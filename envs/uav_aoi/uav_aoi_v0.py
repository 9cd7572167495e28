"""``uav_aoi_v0``: PettingZoo entry points (``env``, ``raw_env``, ``parallel_env``)."""

from __future__ import annotations

from typing import Any

from pettingzoo.utils.conversions import parallel_to_aec_wrapper
from pettingzoo.utils.wrappers import OrderEnforcingWrapper

from ..config import UAVAoIConfig
from .uav_aoi import UAVAoIParallelEnv

raw_env = UAVAoIParallelEnv


class UAVAoIAECEnv(parallel_to_aec_wrapper):
    """PettingZoo's AEC conversion of :class:`UAVAoIParallelEnv` that checks each action in
    its agent's own ``step``.

    PettingZoo's ``parallel_to_aec`` stores the actions and checks them only when the last
    agent steps, so one bad action of an earlier agent made every further step fail until
    ``reset``. Here a bad action raises at once (TypeError or ValueError naming the agent)
    and changes nothing: the same agent may then step with a good action. A done agent's
    only valid action is None (PettingZoo's dead step); anything else raises ValueError.

    :param parallel_env: the ParallelEnv to view.
    """

    def step(self, action: Any) -> None:
        agent = self.agent_selection
        if self.terminations[agent] or self.truncations[agent]:
            if action is not None:
                raise ValueError(
                    f"{agent} is done (the episode was truncated after "
                    f"{self.env.config.episode_length} slots): when an agent is dead, the "
                    "only valid action is None; step each done agent with None, or call "
                    "reset() to start a new episode"
                )
        else:
            action = self.env.check_action(agent, action)
        super().step(action)


def parallel_env(
    config: UAVAoIConfig | None = None, render_mode: str | None = None, **overrides: Any
) -> UAVAoIParallelEnv:
    """The ParallelEnv; ``overrides`` are UAVAoIConfig fields (e.g. ``num_uavs=3``)."""
    return raw_env(config, render_mode=render_mode, **overrides)


def env(
    config: UAVAoIConfig | None = None, render_mode: str | None = None, **overrides: Any
) -> OrderEnforcingWrapper:
    """The AEC view (agents act in turn; the joint step happens after the last one). Each
    action is checked in its agent's own ``step`` (:class:`UAVAoIAECEnv`), under PettingZoo's
    ``OrderEnforcingWrapper`` as ``parallel_to_aec`` gives it."""
    return OrderEnforcingWrapper(
        UAVAoIAECEnv(parallel_env(config, render_mode=render_mode, **overrides))
    )
