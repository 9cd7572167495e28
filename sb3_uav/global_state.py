"""Features extractors for observations that end with the global state.

A slot of a ``with_state`` view (``sb3_uav.vec_env.LocalView(with_state=True)``) observes
``[what the UAV observes (p entries), global state (S entries)]``. The actor must read only
the first part, so that execution needs nothing a UAV cannot observe; a critic or value
function may read the state too. This is centralized training with decentralized execution:
the state reaches the replay buffer and the critic, never the actor.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

__all__ = [
    "LocalAndStateExtractor",
    "ObservationPrefixExtractor",
    "check_critic_observation",
    "prefix_space",
]


def check_critic_observation(
    owner: str, critic_observation: str, choices: tuple[str, ...], state_size: Any
) -> int:
    """Check a policy's ``critic_observation`` and ``state_size`` together; return the size.

    :param owner: the policy class's name, to start each message.
    :param critic_observation: what its critic or value function reads, one of ``choices``;
        ``"state"`` means the observations end with the global state.
    :param choices: the values the policy takes.
    :param state_size: the global state's length: at least 1 with ``"state"``, 0 otherwise.
    :raises ValueError: naming the setting and what is allowed.
    """
    if critic_observation not in choices:
        raise ValueError(
            f"{owner}: critic_observation must be one of {list(choices)}, "
            f"got {critic_observation!r}"
        )
    if isinstance(state_size, bool) or not isinstance(state_size, int) or state_size < 0:
        raise ValueError(f"{owner}: state_size must be an integer >= 0, got {state_size!r}")
    if (critic_observation == "state") != (state_size > 0):
        raise ValueError(
            f"{owner}: state_size must be >= 1 with critic_observation='state' and 0 "
            f"otherwise, got state_size={state_size} with {critic_observation!r} (build "
            "the model with make_model, which sets it from the scenario)"
        )
    return state_size


def prefix_space(observation_space: spaces.Space, state_size: int) -> spaces.Box:
    """The part of a flat Box ``observation_space`` before its last ``state_size`` entries.

    :raises ValueError: not a flat Box, or not longer than ``state_size``.
    """
    if not isinstance(observation_space, spaces.Box) or len(observation_space.shape) != 1:
        raise ValueError(f"a global-state observation must be a flat Box, got {observation_space}")
    size = observation_space.shape[0] - state_size
    if size < 1:
        raise ValueError(
            f"an observation of size {observation_space.shape[0]} cannot end with a global "
            f"state of size {state_size}"
        )
    return spaces.Box(observation_space.low[:size], observation_space.high[:size], dtype=np.float32)


class ObservationPrefixExtractor(BaseFeaturesExtractor):
    """``extractor_class`` applied to each observation without its trailing global state.

    :param observation_space: the whole observation's space (prefix and state).
    :param extractor_class: the extractor of the prefix (what the UAV observes).
    :param state_size: S, the global state's length.
    :param extractor_kwargs: ``extractor_class``'s other arguments.
    """

    def __init__(
        self,
        observation_space: spaces.Box,
        extractor_class: type[BaseFeaturesExtractor],
        state_size: int,
        **extractor_kwargs: Any,
    ) -> None:
        prefix = prefix_space(observation_space, state_size)
        inner = extractor_class(prefix, **extractor_kwargs)
        super().__init__(observation_space, inner.features_dim)
        self.inner = inner
        self.prefix_size = prefix.shape[0]

    def forward(self, observations: th.Tensor) -> th.Tensor:
        return self.inner(observations[:, : self.prefix_size])


class LocalAndStateExtractor(BaseFeaturesExtractor):
    """The UAV's local observation (the first ``local_size`` entries) and the global state
    (the last ``state_size``), concatenated: the input of a critic ``Q(o_n, s, a_n)``. The own
    observation tells the critic which UAV it scores; the state, what every other UAV and
    sensor is doing.

    :param observation_space: the whole observation's space.
    :param local_size: d, the local observation's length.
    :param state_size: S, the global state's length.
    """

    def __init__(self, observation_space: spaces.Box, local_size: int, state_size: int) -> None:
        prefix_space(observation_space, state_size)
        if not 1 <= local_size <= observation_space.shape[0] - state_size:
            raise ValueError(
                f"local_size {local_size} does not fit an observation of size "
                f"{observation_space.shape[0]} ending with a state of size {state_size}"
            )
        super().__init__(observation_space, local_size + state_size)
        self.local_size = local_size
        self.state_start = observation_space.shape[0] - state_size

    def forward(self, observations: th.Tensor) -> th.Tensor:
        return th.cat(
            [observations[:, : self.local_size], observations[:, self.state_start :]], dim=1
        )
