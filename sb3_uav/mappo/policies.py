"""MAPPO (Yu et al., "The Surprising Effectiveness of PPO in Cooperative Multi-Agent Games") as
an SB3 PPO policy: a decentralized actor and a value function that sees the global state.

Each slot observes ``[o_n, s]``: its local observation and the global state of its env copy
(``sb3_uav.vec_env.LocalView(with_state=True)``, built by ``make_model`` when
``policy_kwargs.critic_observation`` is ``"state"``). The value function reads both, the
agent-specific global state of the MAPPO paper; the actor reads ``o_n`` with the state zeroed,
so its actions never depend on the state and execution needs only what a UAV observes. IPPO
is SB3's PPO with its ``MlpPolicy`` on the local view.
"""

from __future__ import annotations

from typing import Any

import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.type_aliases import Schedule

from sb3_uav.global_state import check_critic_observation, prefix_space

CRITIC_OBSERVATIONS = ("local", "state")


class WithoutStateExtractor(BaseFeaturesExtractor):
    """The observation with its trailing global state set to zero: the actor's input. It has
    the whole observation's size, as SB3's ``MlpExtractor`` needs one input size for the actor
    and the value function.

    :param observation_space: the whole observation's space (local part and state).
    :param state_size: S, the global state's length.
    """

    def __init__(self, observation_space: spaces.Box, state_size: int) -> None:
        prefix = prefix_space(observation_space, state_size)
        super().__init__(observation_space, observation_space.shape[0])
        self.state_start = prefix.shape[0]

    def forward(self, observations: th.Tensor) -> th.Tensor:
        local = observations[:, : self.state_start]
        return th.cat([local, th.zeros_like(observations[:, self.state_start :])], dim=1)


class MAPPOPolicy(ActorCriticPolicy):
    """PPO actor-critic policy of MAPPO: decentralized actor, value function ``V(o_n, s)``.

    Takes ``ActorCriticPolicy``'s arguments; ``share_features_extractor`` must stay False with
    the state (the actor and the value function read different inputs).

    :param critic_observation: ``"state"`` (MAPPO): the value function reads the local
        observation and the global state that ends each observation; ``"local"``: it reads
        the local observation only (IPPO's value function).
    :param state_size: the global state's length S at the end of each observation
        (``sb3_uav.envs.observation.global_state_size``): at least 1 with
        ``critic_observation="state"``, 0 otherwise.
    """

    observation_space: spaces.Box

    def __init__(
        self,
        observation_space: spaces.Box,
        action_space: spaces.Box,
        lr_schedule: Schedule,
        *args: Any,
        critic_observation: str = "state",
        state_size: int = 0,
        **kwargs: Any,
    ) -> None:
        check_critic_observation("MAPPOPolicy", critic_observation, CRITIC_OBSERVATIONS, state_size)
        if state_size and kwargs.get("share_features_extractor", False):
            raise ValueError(
                "MAPPOPolicy: share_features_extractor must be False: the actor reads the "
                "local observation, the value function the state too"
            )
        self.critic_observation = critic_observation
        self.state_size = state_size
        if state_size:
            kwargs["share_features_extractor"] = False
        super().__init__(observation_space, action_space, lr_schedule, *args, **kwargs)

    def _build(self, lr_schedule: Schedule) -> None:
        if self.state_size:
            # Both extractors have no parameters: swapping the actor's before the networks
            # and the optimizer are built changes nothing but its input.
            actor_input = WithoutStateExtractor(self.observation_space, self.state_size)
            self.features_extractor = actor_input
            self.pi_features_extractor = actor_input
        super()._build(lr_schedule)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        return {
            **super()._get_constructor_parameters(),
            "critic_observation": self.critic_observation,
            "state_size": self.state_size,
        }
