"""MADDPG (Lowe et al. 2017) and MATD3 as SB3 off-policy algorithms on the centralized env.

One replay-buffer entry is one *joint* transition of ``sb3_uav.envs.UAVAoICentralizedEnv``: the
``(N, d)`` observation, the ``(N, a)`` action, the team reward and the next ``(N, d)``
observation. Every gradient step updates all N agents at once through the shared actor and
the shared centralized critic (see :mod:`sb3_uav.maddpg.policies`).
"""

from __future__ import annotations

import copy
from typing import Any, ClassVar, Self

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.noise import ActionNoise, VectorizedActionNoise
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.common.utils import polyak_update
from stable_baselines3.td3 import TD3
from torch.nn import functional as F

from sb3_uav.maddpg.policies import CentralizedCritic, DecentralizedActor, MADDPGPolicy

# The env factory lives with the other VecEnvs; re-exported here, where sb3_uav.maddpg takes it.
from sb3_uav.vec_env import make_centralized_vec_env as make_centralized_vec_env

# |u| above which tanh(u) is within 1% of +-1 (atanh(0.99) = 2.647): an action component there
# passes less than 2% of the critic's gradient back to the actor.
_SATURATED_PRE_TANH = 2.647


def _check_action_noise(noise: ActionNoise | None, action_shape: tuple[int, ...]) -> None:
    """ValueError unless ``noise`` draws in the joint action's shape ``(N, a)``.

    SB3 adds ``action_noise()`` to the ``(n_envs, N, a)`` actions, so one agent's ``(a,)``
    noise would give every agent the same draw (n_envs = 1) or fail to broadcast (n_envs > 1).
    An ``ActionNoise`` does not expose its shape, so one draw of a copy tells it; the global
    NumPy state SB3's noises draw from is restored, so the probe leaves the run's random
    stream as it was.

    :param noise: the action noise or None (a ``VectorizedActionNoise``: its base noise).
    :param action_shape: the joint action shape ``(N, a)``.
    """
    if isinstance(noise, VectorizedActionNoise):
        noise = noise.base_noise
    if noise is None:
        return
    state = np.random.get_state()  # noqa: NPY002 (SB3's noises draw from the global RNG)
    try:
        shape = np.shape(copy.deepcopy(noise)())
    finally:
        np.random.set_state(state)  # noqa: NPY002
    if shape != tuple(action_shape):
        raise ValueError(
            f"action_noise draws shape {shape}; MADDPG needs the joint action's "
            f"{tuple(action_shape)}, one independent draw per agent: build it in that shape "
            f"(e.g. NormalActionNoise(np.zeros({tuple(action_shape)}), sigma * "
            f"np.ones({tuple(action_shape)}))) or give it as hyperparameter data "
            "(action_noise: {type: normal, sigma: s}), which "
            "sb3_uav.learners.factory.sb3_kwargs builds in the env's action shape"
        )


class MADDPG(TD3):
    """Multi-agent DDPG with a centralized critic (Lowe et al. 2017), parameter-shared.

    Decentralized actor ``mu(o_n)`` and centralized critic ``Q_n(x, a_1..a_N)``, both shared
    by all agents (see :class:`sb3_uav.maddpg.MADDPGPolicy`). Per gradient step, on a batch of
    joint transitions with team reward r:

    - critic: ``Q_n(x, a) -> r + gamma * min_k Q'_{k,n}(x', mu'(o'_1), ..., mu'(o'_N))`` for
      every agent n, the loss averaged over batch and agents (and summed over critics);
    - actor (every ``policy_delay`` steps): maximise ``Q_{1,n}(x, a_1, .., mu(o_n), .., a_N)``
      averaged over batch and agents: agent n's action from the current policy, every other
      agent's action **from the replay buffer**, the paper's gradient (its eq. 5); then
      Polyak-update the targets.

    Plain MADDPG has one critic, no delay and no target smoothing (SB3's DDPG settings). The
    TD3 ingredients are flags: ``policy_kwargs=dict(n_critics=2)`` (twin critics),
    ``policy_delay=2`` (delayed policy updates) and ``target_policy_noise=0.2`` with
    ``target_noise_clip=0.5`` (target policy smoothing): all three together are MATD3
    (:class:`MATD3`). Action noise has the joint action's shape ``(N, a)``, as in SB3 the
    action space's, so that every agent explores with its own independent draw.

    :param policy: the policy (``"MlpPolicy"`` = :class:`MADDPGPolicy`).
    :param env: the centralized VecEnv (:func:`make_centralized_vec_env`).
    :param learning_rate: Adam learning rate of actor and critic (or a schedule).
    :param buffer_size: replay buffer size, in joint transitions.
    :param learning_starts: joint transitions collected with uniform random actions first.
    :param batch_size: joint transitions per gradient step.
    :param tau: Polyak coefficient of the target updates.
    :param gamma: discount factor.
    :param train_freq: update every ``train_freq`` steps (or ``(n, "step"|"episode")``).
    :param gradient_steps: gradient steps per update; -1: one per joint transition collected.
    :param action_noise: exploration noise of the joint action's shape ``(N, a)``.
    :param replay_buffer_class: replay buffer class (None: SB3's choice).
    :param replay_buffer_kwargs: its keyword arguments.
    :param optimize_memory_usage: SB3's memory-efficient replay buffer.
    :param n_steps: n-step returns (SB3's ``NStepReplayBuffer``).
    :param policy_delay: critic updates per actor and target update (1: MADDPG).
    :param target_policy_noise: std of the Gaussian noise on the target actions (0: none).
    :param target_noise_clip: absolute clip of that noise.
    :param normalize_reward: train the critic on ``(r - m) / s``, with m and s the mean and
        std of the rewards in the replay buffer at the first gradient step (the
        ``learning_starts`` warm-up data), then frozen (``reward_mean``, ``reward_std``; saved
        with the model). Without it the team reward's mean (about -7 per slot here, Q near
        -175) makes the first critic updates one large uniform shift whose action gradient
        points the same way in every state, and the actor's first updates saturate its tanh
        (docs/results.md). With no terminal states (the UAV envs only truncate) a constant
        shift and a positive scale of the reward leave the greedy policy unchanged; an env
        whose episodes terminate would see its terminal values moved by the shift.
    :param pre_tanh_penalty: weight of the mean squared pre-tanh actor output in the actor
        loss (the action regulariser of Lowe et al.'s reference code, 1e-3 there): a
        saturated tanh passes almost no gradient, so without it nothing pulls a saturated
        actor back; 0 turns it off.
    :param max_grad_norm: clip the actor's and the critic's gradient norms to this value
        before each step (Lowe et al.'s code: 0.5); None: no clipping.
    :param stats_window_size: episodes averaged in the rollout logs.
    :param tensorboard_log: TensorBoard folder or None.
    :param policy_kwargs: policy keyword arguments (``n_critics`` defaults to 1 here).
    :param verbose: 0, 1 or 2.
    :param seed: random seed.
    :param device: torch device.
    :param _init_setup_model: build the networks now.
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {"MlpPolicy": MADDPGPolicy}
    policy: MADDPGPolicy
    actor: DecentralizedActor
    actor_target: DecentralizedActor
    critic: CentralizedCritic
    critic_target: CentralizedCritic
    default_n_critics: ClassVar[int] = 1

    def __init__(
        self,
        policy: str | type[MADDPGPolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 1e-3,
        buffer_size: int = 1_000_000,
        learning_starts: int = 100,
        batch_size: int = 256,
        tau: float = 0.005,
        gamma: float = 0.99,
        train_freq: int | tuple[int, str] = 1,
        gradient_steps: int = 1,
        action_noise: ActionNoise | None = None,
        replay_buffer_class: type[ReplayBuffer] | None = None,
        replay_buffer_kwargs: dict[str, Any] | None = None,
        optimize_memory_usage: bool = False,
        n_steps: int = 1,
        policy_delay: int = 1,
        target_policy_noise: float = 0.0,
        target_noise_clip: float = 0.5,
        normalize_reward: bool = True,
        pre_tanh_penalty: float = 1e-3,
        max_grad_norm: float | None = None,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
    ) -> None:
        if isinstance(policy_delay, bool) or not isinstance(policy_delay, int) or policy_delay < 1:
            raise ValueError(f"policy_delay must be an integer >= 1, got {policy_delay!r}")
        if target_policy_noise < 0 or target_noise_clip < 0:
            raise ValueError(
                "target_policy_noise and target_noise_clip must be >= 0, got "
                f"{target_policy_noise}, {target_noise_clip}"
            )
        if normalize_reward and n_steps > 1 and not gamma < 1:
            raise ValueError("normalize_reward with n_steps > 1 needs gamma < 1")
        if pre_tanh_penalty < 0:
            raise ValueError(f"pre_tanh_penalty must be >= 0, got {pre_tanh_penalty}")
        if max_grad_norm is not None and not max_grad_norm > 0:
            raise ValueError(f"max_grad_norm must be > 0 or None, got {max_grad_norm}")
        self.normalize_reward = normalize_reward
        self.pre_tanh_penalty = pre_tanh_penalty
        self.max_grad_norm = max_grad_norm
        # Set at the first gradient step from the warm-up data (saved with the model).
        self.reward_mean: float | None = None
        self.reward_std: float | None = None
        super().__init__(
            policy,
            env,
            learning_rate=learning_rate,
            buffer_size=buffer_size,
            learning_starts=learning_starts,
            batch_size=batch_size,
            tau=tau,
            gamma=gamma,
            train_freq=train_freq,
            gradient_steps=gradient_steps,
            action_noise=action_noise,
            replay_buffer_class=replay_buffer_class,
            replay_buffer_kwargs=replay_buffer_kwargs,
            optimize_memory_usage=optimize_memory_usage,
            n_steps=n_steps,
            policy_delay=policy_delay,
            target_policy_noise=target_policy_noise,
            target_noise_clip=target_noise_clip,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            policy_kwargs=policy_kwargs,
            verbose=verbose,
            seed=seed,
            device=device,
            _init_setup_model=False,
        )
        # As SB3's DDPG: the number of critics is a policy argument with this class's default.
        self.policy_kwargs.setdefault("n_critics", self.default_n_critics)
        if _init_setup_model:
            self._setup_model()

    def _setup_learn(
        self,
        total_timesteps: int,
        callback: MaybeCallback = None,
        reset_num_timesteps: bool = True,
        tb_log_name: str = "run",
        progress_bar: bool = False,
    ) -> tuple[int, BaseCallback]:
        # Checked here, not in the constructor: load() and users set action_noise afterwards.
        # The policy accepted only a Box action space (N, a) (sb3_uav.maddpg.policies).
        assert isinstance(self.action_space, spaces.Box)
        _check_action_noise(self.action_noise, self.action_space.shape)
        return super()._setup_learn(
            total_timesteps, callback, reset_num_timesteps, tb_log_name, progress_bar
        )

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        self.policy.set_training_mode(True)
        self._update_learning_rate([self.actor.optimizer, self.critic.optimizer])

        actor_losses, critic_losses, pre_tanh_abs, saturated = [], [], [], []
        for _ in range(gradient_steps):
            self._n_updates += 1
            replay_data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)  # type: ignore[union-attr]
            discounts = replay_data.discounts if replay_data.discounts is not None else self.gamma
            observations = replay_data.observations
            actions = replay_data.actions
            rewards = replay_data.rewards
            if self.normalize_reward:
                reward_mean, reward_std = self._reward_statistics()
                # An n-step reward sums gamma^k r_k up to its discount gamma^n, so its shift
                # is the mean times 1 + gamma + ... + gamma^(n-1).
                shift: float | th.Tensor = reward_mean
                if replay_data.discounts is not None:
                    shift = reward_mean * (1 - replay_data.discounts) / (1 - self.gamma)
                rewards = (rewards - shift) / reward_std

            with th.no_grad():
                next_actions = self.actor_target(replay_data.next_observations)
                if self.target_policy_noise > 0:
                    noise = th.randn_like(next_actions) * self.target_policy_noise
                    noise = noise.clamp(-self.target_noise_clip, self.target_noise_clip)
                    next_actions = (next_actions + noise).clamp(-1, 1)
                next_q_values = th.stack(
                    self.critic_target.agent_q_values(replay_data.next_observations, next_actions)
                ).amin(dim=0)
                # The team reward (B, 1) is every agent's reward.
                target_q_values = rewards + (1 - replay_data.dones) * discounts * next_q_values

            current_q_values = self.critic.agent_q_values(observations, actions)
            critic_loss = sum(F.mse_loss(current, target_q_values) for current in current_q_values)
            assert isinstance(critic_loss, th.Tensor)
            critic_losses.append(critic_loss.item())

            self.critic.optimizer.zero_grad()
            critic_loss.backward()
            if self.max_grad_norm is not None:
                th.nn.utils.clip_grad_norm_(self.critic.parameters(), self.max_grad_norm)
            self.critic.optimizer.step()

            if self._n_updates % self.policy_delay == 0:
                pre_tanh = self.actor.pre_activation(observations)
                (own_q_values,) = self.critic.agent_q_values(
                    observations, actions, own_actions=th.tanh(pre_tanh), first_only=True
                )
                actor_loss = -own_q_values.mean()
                if self.pre_tanh_penalty > 0:
                    actor_loss = actor_loss + self.pre_tanh_penalty * pre_tanh.pow(2).mean()
                actor_losses.append(actor_loss.item())
                pre_tanh_abs.append(pre_tanh.detach().abs().mean().item())
                saturated.append(
                    (pre_tanh.detach().abs() > _SATURATED_PRE_TANH).float().mean().item()
                )

                self.actor.optimizer.zero_grad()
                actor_loss.backward()
                if self.max_grad_norm is not None:
                    th.nn.utils.clip_grad_norm_(self.actor.parameters(), self.max_grad_norm)
                self.actor.optimizer.step()

                polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)
                polyak_update(self.actor.parameters(), self.actor_target.parameters(), self.tau)
                # Running statistics (batch norm) are copied, as in SB3's TD3.
                critic_stats = (self.critic_batch_norm_stats, self.critic_batch_norm_stats_target)
                polyak_update(*critic_stats, 1.0)
                polyak_update(self.actor_batch_norm_stats, self.actor_batch_norm_stats_target, 1.0)

        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        if actor_losses:
            self.logger.record("train/actor_loss", np.mean(actor_losses))
            self.logger.record("train/actor_pre_tanh_abs", np.mean(pre_tanh_abs))
            self.logger.record("train/actor_saturated_fraction", np.mean(saturated))
        self.logger.record("train/critic_loss", np.mean(critic_losses))
        if self.reward_mean is not None:
            self.logger.record("train/reward_mean", self.reward_mean)
            self.logger.record("train/reward_std", self.reward_std)

    def _reward_statistics(self) -> tuple[float, float]:
        """``(reward_mean, reward_std)``, frozen by :meth:`_set_reward_statistics` the first
        time."""
        if self.reward_mean is None:
            self._set_reward_statistics()
        # Both set together, by _set_reward_statistics or with a saved model.
        assert self.reward_mean is not None and self.reward_std is not None
        return self.reward_mean, self.reward_std

    def _set_reward_statistics(self) -> None:
        """Freeze ``reward_mean`` and ``reward_std``: the one-step rewards in the buffer now,
        as ``sample`` gives them to the critic (through a ``VecNormalize``'s reward scaling
        when there is one)."""
        buffer = self.replay_buffer
        assert buffer is not None
        stored = buffer.rewards if buffer.full else buffer.rewards[: buffer.pos]
        rewards = np.asarray(stored, dtype=np.float64)
        if self._vec_normalize_env is not None:
            rewards = self._vec_normalize_env.normalize_reward(rewards)
        self.reward_mean = float(rewards.mean())
        # A constant reward (std 0) needs no scaling, only the shift.
        std = float(rewards.std())
        self.reward_std = std if std > 1e-8 else 1.0

    def learn(
        self,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str = "MADDPG",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> Self:
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )


class MATD3(MADDPG):
    """MADDPG with TD3's three changes (Ackermann et al. 2019): twin critics (the target
    takes the minimum of both), delayed policy updates and target policy smoothing.

    Only the defaults differ from :class:`MADDPG`: ``policy_delay=2``,
    ``target_policy_noise=0.2``, ``target_noise_clip=0.5`` and ``n_critics=2`` (SB3's TD3
    values); the parameters are :class:`MADDPG`'s.
    """

    default_n_critics: ClassVar[int] = 2

    def __init__(
        self,
        policy: str | type[MADDPGPolicy],
        env: GymEnv | str,
        *args: Any,
        policy_delay: int = 2,
        target_policy_noise: float = 0.2,
        target_noise_clip: float = 0.5,
        **kwargs: Any,
    ) -> None:
        # Passed by keyword inside kwargs: mypy refuses keywords after *args, which could
        # fill the same parameters by position (such a clash stays Python's TypeError).
        kwargs.update(
            policy_delay=policy_delay,
            target_policy_noise=target_policy_noise,
            target_noise_clip=target_noise_clip,
        )
        super().__init__(policy, env, *args, **kwargs)

    def learn(
        self,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str = "MATD3",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> Self:
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )
