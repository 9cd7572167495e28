"""MADDPG policies: decentralized shared actor, centralized shared critic (Lowe et al. 2017).

The policy works on the centralized env (``sb3_uav.envs.UAVAoICentralizedEnv``): observation Box
``(N, d)`` whose row n is UAV n's local observation, action Box ``(N, a)``.

- The actor is one MLP shared by all agents and applied to each row alone: agent n's action
  depends on ``o_n`` only, so the trained policy runs decentralized. It accepts any array of
  rows ``(..., d)`` and returns ``(..., a)``: a joint observation ``(N, d)``, a batch
  ``(B, N, d)`` or the flattened rows ``(B * N, d)`` that ``sb3_uav.evaluation`` passes.
- The critic is one centralized ``Q(x, a_1..a_N)`` on the flattened joint observation and
  joint action, shared by all agents. Agent n's value ``Q_n`` is that critic on the joint
  input rolled *own-first* (agent n's row and action first, the others after it in cyclic
  order n+1, ..., n-1), see :class:`CentralizedCritic`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import ContinuousCritic
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, FlattenExtractor
from stable_baselines3.common.type_aliases import Schedule
from stable_baselines3.td3.policies import Actor, TD3Policy
from torch import nn

DEFAULT_NET_ARCH = {"pi": [128, 128, 64], "qf": [128, 128, 64]}
"""The CADTC authors' actor and critic MLPs (their README), used when ``net_arch`` is None."""


def agent_spaces(
    observation_space: spaces.Space, action_space: spaces.Space
) -> tuple[int, spaces.Box, spaces.Box]:
    """``(N, local observation space (d,), local action space (a,))`` of joint Box spaces.

    :param observation_space: Box ``(N, d)``, the same bounds in every row.
    :param action_space: Box ``(N, a)``, the same bounds in every row.
    """
    observation_box = _joint_box("observation", observation_space)
    action_box = _joint_box("action", action_space)
    num_agents = observation_box.shape[0]
    if action_box.shape[0] != num_agents:
        raise ValueError(
            f"the observation space has {num_agents} agent rows but the action space has "
            f"{action_box.shape[0]}"
        )
    local_observation = spaces.Box(
        observation_box.low[0], observation_box.high[0], dtype=observation_box.dtype
    )
    local_action = spaces.Box(action_box.low[0], action_box.high[0], dtype=action_box.dtype)
    return num_agents, local_observation, local_action


def _joint_box(name: str, space: spaces.Space) -> spaces.Box:
    """``space`` as a 2-D Box whose N rows all have the same bounds, else ValueError.

    :param name: ``"observation"`` or ``"action"`` (for the messages).
    :param space: the joint space.
    """
    if not isinstance(space, spaces.Box) or len(space.shape) != 2:
        raise ValueError(
            f"MADDPG needs the centralized env (sb3_uav.maddpg.make_centralized_vec_env): "
            f"a Box {name} space of shape (N, {'d' if name == 'observation' else 'a'}), "
            f"got {space}"
        )
    # One actor serves every agent, so every row must mean the same thing.
    if not (np.all(space.low == space.low[:1]) and np.all(space.high == space.high[:1])):
        raise ValueError(f"every agent's row of the {name} space must have the same bounds")
    return space


class DecentralizedActor(Actor):
    """TD3's deterministic actor on one agent's local observation, applied row by row.

    Built on the local spaces (``(d,)`` in, ``(a,)`` out); ``forward`` takes ``(..., d)`` and
    returns ``(..., a)``, each output row computed from its input row alone.

    :param observation_space: one agent's observation space ``(d,)``.
    :param action_space: one agent's action space ``(a,)``.
    :param net_arch: hidden layers of the MLP.
    :param features_extractor: extractor of a local observation.
    :param features_dim: its output size.
    :param activation_fn: activation between layers.
    :param normalize_images: SB3's image flag (unused for Box vectors).
    """

    # SB3 types it as any Space; this actor is only built on a local Box (make_actor).
    observation_space: spaces.Box

    def pre_activation(self, obs: th.Tensor) -> th.Tensor:
        """The MLP's output before the final tanh, ``(..., a)`` for ``(..., d)``: what the
        pre-tanh penalty of :class:`sb3_uav.maddpg.MADDPG` acts on and what tells a saturated
        actor (``|u| >> 1``, where the tanh passes almost no gradient)."""
        rows = obs.reshape(-1, self.observation_space.shape[0])
        features = self.extract_features(rows, self.features_extractor)
        pre = self.mu[:-1](features)
        return pre.reshape(*obs.shape[:-1], pre.shape[-1])

    def forward(self, obs: th.Tensor) -> th.Tensor:
        return self.mu[-1](self.pre_activation(obs))


class CentralizedCritic(ContinuousCritic):
    """SB3's ``ContinuousCritic`` on the flattened joint observation and action, one per agent
    view: ``agent_q_values`` gives every agent's ``Q_n`` from the same weights.

    **Own-first ordering.** ``Q_n(x, a) = Q(roll_n(x), roll_n(a))`` where ``roll_n`` puts agent
    n's row first and the others after it in cyclic order. Why this rather than an agent-id
    one-hot: the UAVs are interchangeable and share the team reward, so the true value of a
    joint state-action does not depend on which label each UAV carries. Rolling feeds the
    shared critic N relabelled views of every sampled transition (all with the same target
    structure), puts the acting agent in the same input slot as its own observation in the
    actor (slot 0), and keeps the input at ``N * d + N * a`` values. A one-hot would instead
    let the critic learn label-specific values the problem does not have, and tie the
    learned weights to the labels.

    ``forward``/``q1_forward`` (SB3's) take the joint input as given: agent 0's view.

    :param observation_space: joint observation space ``(N, d)``.
    :param action_space: joint action space ``(N, a)``.
    :param net_arch: hidden layers of each Q MLP.
    :param features_extractor: extractor of the joint observation (flattening).
    :param features_dim: its output size (``N * d`` for flattening).
    :param activation_fn: activation between layers.
    :param normalize_images: SB3's image flag (unused for Box vectors).
    :param n_critics: number of Q networks (1: MADDPG, 2: MATD3's twin critics).
    :param share_features_extractor: must be False (the actor's extractor reads one row).
    """

    # The buffer registered in __init__ (nn.Module's attribute lookup types it Tensor | Module).
    own_first: th.Tensor

    def __init__(
        self,
        observation_space: spaces.Box,
        action_space: spaces.Box,
        net_arch: list[int],
        features_extractor: BaseFeaturesExtractor,
        features_dim: int,
        activation_fn: type[nn.Module] = nn.ReLU,
        normalize_images: bool = True,
        n_critics: int = 1,
        share_features_extractor: bool = False,
    ) -> None:
        super().__init__(
            observation_space,
            action_space,
            net_arch,
            features_extractor,
            features_dim,
            activation_fn,
            normalize_images,
            n_critics,
            share_features_extractor,
        )
        num_agents = observation_space.shape[0]
        # own_first[n, j] = the agent in slot j of agent n's view.
        own_first = (th.arange(num_agents)[:, None] + th.arange(num_agents)[None, :]) % num_agents
        # Not persistent: derived from N, so saved models do not carry it.
        self.register_buffer("own_first", own_first, persistent=False)

    def _own_first_inputs(
        self, obs: th.Tensor, actions: th.Tensor, own_actions: th.Tensor | None
    ) -> tuple[th.Tensor, th.Tensor]:
        batch_size, num_agents = obs.shape[:2]
        actions = actions.reshape(batch_size, num_agents, -1)
        views_obs = obs[:, self.own_first]
        views_actions = actions[:, self.own_first]
        if own_actions is not None:
            own_actions = own_actions.reshape(batch_size, num_agents, 1, -1)
            views_actions = th.cat([own_actions, views_actions[:, :, 1:]], dim=2)
        return (
            views_obs.reshape(batch_size * num_agents, *obs.shape[1:]),
            views_actions.reshape(batch_size * num_agents, -1),
        )

    def agent_q_values(
        self,
        obs: th.Tensor,
        actions: th.Tensor,
        own_actions: th.Tensor | None = None,
        first_only: bool = False,
    ) -> tuple[th.Tensor, ...]:
        """Every agent's ``Q_n``: one ``(B, N)`` tensor per critic.

        :param obs: joint observations ``(B, N, d)``.
        :param actions: joint actions ``(B, N, a)`` or flat ``(B, N * a)`` (the replay buffer's).
        :param own_actions: if given ``(B, N, a)``, agent n's own action in ``Q_n`` is
            ``own_actions[:, n]`` while the others stay those of ``actions`` (the MADDPG actor
            update: own action from the current policy, the others from the buffer).
        :param first_only: only the first critic (the actor update, as TD3's ``q1_forward``).
        """
        batch_size, num_agents = obs.shape[:2]
        views_obs, views_actions = self._own_first_inputs(obs, actions, own_actions)
        features = self.extract_features(views_obs, self.features_extractor)
        q_input = th.cat([features, views_actions], dim=1)
        networks = self.q_networks[:1] if first_only else self.q_networks
        return tuple(q_net(q_input).reshape(batch_size, num_agents) for q_net in networks)


class MADDPGPolicy(TD3Policy):
    """Actor and critic(s), with targets, for :class:`sb3_uav.maddpg.MADDPG`.

    :param observation_space: joint observation space Box ``(N, d)``.
    :param action_space: joint action space Box ``(N, a)``.
    :param lr_schedule: learning-rate schedule.
    :param net_arch: ``{"pi": [...], "qf": [...]}`` or one list for both; ``None``: the
        authors' ``[128, 128, 64]`` for both.
    :param activation_fn: activation between layers.
    :param features_extractor_class: extractor of one agent's local observation (the actor's);
        the critic always flattens the joint observation.
    :param features_extractor_kwargs: its keyword arguments.
    :param normalize_images: SB3's image flag (unused for Box vectors).
    :param optimizer_class: optimizer of actor and critic.
    :param optimizer_kwargs: its keyword arguments (besides the learning rate).
    :param n_critics: Q networks (1: MADDPG; 2: MATD3's twin critics).
    :param share_features_extractor: must be False: the actor reads one agent's row, the
        critic the joint observation.
    """

    # SB3 types it as any Space; agent_spaces has checked it is the joint Box (N, d).
    observation_space: spaces.Box
    actor: DecentralizedActor
    actor_target: DecentralizedActor
    critic: CentralizedCritic
    critic_target: CentralizedCritic

    def __init__(
        self,
        observation_space: spaces.Box,
        action_space: spaces.Box,
        lr_schedule: Schedule,
        net_arch: list[int] | dict[str, list[int]] | None = None,
        activation_fn: type[nn.Module] = nn.ReLU,
        features_extractor_class: type[BaseFeaturesExtractor] = FlattenExtractor,
        features_extractor_kwargs: dict[str, Any] | None = None,
        normalize_images: bool = True,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
        n_critics: int = 1,
        share_features_extractor: bool = False,
    ) -> None:
        agent_spaces(observation_space, action_space)
        if share_features_extractor:
            raise ValueError(
                "share_features_extractor must be False for MADDPG: the actor reads one agent's "
                "local observation, the critic the joint observation"
            )
        if isinstance(n_critics, bool) or not isinstance(n_critics, int) or n_critics < 1:
            raise ValueError(f"n_critics must be an integer >= 1, got {n_critics!r}")
        super().__init__(
            observation_space,
            action_space,
            lr_schedule,
            net_arch=DEFAULT_NET_ARCH if net_arch is None else net_arch,
            activation_fn=activation_fn,
            features_extractor_class=features_extractor_class,
            features_extractor_kwargs=features_extractor_kwargs,
            normalize_images=normalize_images,
            optimizer_class=optimizer_class,
            optimizer_kwargs=optimizer_kwargs,
            n_critics=n_critics,
            share_features_extractor=False,
        )

    @property
    def num_agents(self) -> int:
        """N, the agent rows of the joint observation."""
        return self.observation_space.shape[0]

    def make_actor(self, features_extractor: BaseFeaturesExtractor | None = None) -> Actor:
        _, local_observation, local_action = agent_spaces(self.observation_space, self.action_space)
        if features_extractor is None:
            features_extractor = self.features_extractor_class(
                local_observation, **self.features_extractor_kwargs
            )
        actor_kwargs: dict[str, Any] = {
            **self.actor_kwargs,
            "observation_space": local_observation,
            "action_space": local_action,
            "features_extractor": features_extractor,
            "features_dim": features_extractor.features_dim,
        }
        return DecentralizedActor(**actor_kwargs).to(self.device)

    def make_critic(
        self, features_extractor: BaseFeaturesExtractor | None = None
    ) -> ContinuousCritic:
        if features_extractor is None:
            features_extractor = FlattenExtractor(self.observation_space)
        critic_kwargs: dict[str, Any] = {
            **self.critic_kwargs,
            "features_extractor": features_extractor,
            "features_dim": features_extractor.features_dim,
        }
        return CentralizedCritic(**critic_kwargs).to(self.device)

    def predict(
        self,
        # BasePolicy's type; a dict (no Dict observation spaces here) fails in np.asarray.
        observation: np.ndarray | dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """Actions ``(..., a)`` for observation rows ``(..., d)``.

        A joint observation ``(N, d)`` gives ``(N, a)``, a batch ``(B, N, d)`` gives
        ``(B, N, a)``, flattened rows ``(B * N, d)`` give ``(B * N, a)`` and one agent's
        ``(d,)`` gives ``(a,)``: each row's action depends on that row only, so the three
        readings of a 2-D array agree. The actor is deterministic (``deterministic`` is
        ignored, as in TD3); ``state`` is returned unchanged.
        """
        if isinstance(observation, tuple) and len(observation) == 2:
            raise ValueError(
                "predict() got a tuple: pass the observation array, not Gymnasium's "
                "(observation, info) from reset()"
            )
        self.set_training_mode(False)
        obs = np.asarray(observation, dtype=np.float32)
        obs_dim = self.observation_space.shape[1]
        if obs.ndim not in (1, 2, 3) or obs.shape[-1] != obs_dim:
            raise ValueError(
                f"observation must hold agent rows of size {obs_dim}: (d,), (N, d), (B, N, d) or "
                f"(B * N, d), got shape {obs.shape}"
            )
        with th.no_grad():
            actions = self.actor(th.as_tensor(obs, device=self.device)).cpu().numpy()
        return self.actor.unscale_action(actions), state
