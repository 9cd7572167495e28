"""Leaner TD3/DDPG updates: SB3's ``TD3.train`` in fewer CPU-seconds, with SB3's numbers.

:class:`FastDDPG` and :class:`FastTD3` are SB3's DDPG and TD3 with a leaner ``train`` (and
collection): the same hyperparameters, gradient steps, batches, networks, random draws,
losses and parameters as SB3's, bit for bit (``tests/test_training_speed.py`` trains both
from one seed and compares every loss, parameter, Adam moment and generator state), with
less work. Its levers (:data:`EXACT_LEVERS`):

- ``sampling``: the replay batch from the same two ``np.random.randint`` draws as SB3's
  ``ReplayBuffer.sample``, gathered with one ``np.take`` per field on the buffer seen flat,
  the tensors sharing that copy (SB3 fancy-indexes, then copies again into a tensor);
- ``target``: DDPG's target-policy noise is clipped to 0, so it is drawn (the torch
  generator moves as in SB3) but not added; one critic's minimum over critics is itself;
- ``actor_backward``: the actor loss back-propagates to the actor's parameters only
  (``backward(inputs=...)``); SB3's also accumulates the critic's weight gradients, which no
  step reads (the next critic step clears them first);
- ``foreach_adam`` and ``lean_adam``: Adam's arithmetic op by op as torch's single-tensor
  Adam, as one ``torch._foreach_*`` call per op over all tensors (:func:`adam_step`), and
  gradients cleared without ``zero_grad``'s hooks (the first step, which makes Adam's
  state, is torch's own ``foreach`` step);
- ``foreach_polyak``: the target networks' Polyak update as two ``torch._foreach_*`` calls,
  SB3's ``mul_(1 - tau)`` then ``add(alpha=tau)``;
- ``inference_mode``: ``predict`` (collection and evaluation) runs under
  ``torch.inference_mode`` (SB3's runs under ``no_grad``);
- ``batched_noise``: SB3's per-slot exploration noise drawn for all slots at once
  (:class:`sb3_uav.noise.BatchedActionNoise`: the same draws of NumPy's global generator).

The GRU of CADTC's extractor has its gradient written out (``sb3_uav.cadtc.policies``), the
same bits as autograd's. Two more levers, :data:`ROUNDING_LEVERS`, are off by default: the
same algorithm with other rounding (about 1e-7 relative per step; a run drifts from SB3's).

Periodic resets (``reset_every_episodes``, off by default, :meth:`FastUpdates.reset_networks`)
re-initialise the actor, the critics, their targets and both optimizers every so many joint
episodes, keeping the replay buffer: the primacy-bias resets of Nikishin et al. 2022.

``make_model`` (``sb3_uav.learners.factory``) builds the DDPG and TD3 learners (cadtc, cadtc-nosc,
ddpg, td3) with these classes. A model file saved by one loads into the other (SB3 saves no
algorithm class); a model loaded with SB3's class trains as SB3 does, to the same numbers.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, ClassVar

import numpy as np
import torch as th
import torch.optim.optimizer as _optimizer
from stable_baselines3 import DDPG, TD3
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.noise import ActionNoise, VectorizedActionNoise
from stable_baselines3.common.type_aliases import MaybeCallback
from stable_baselines3.common.utils import polyak_update
from torch.nn import functional as F

from sb3_uav.noise import BatchedActionNoise

__all__ = [
    "EXACT_LEVERS",
    "FAST_ALGORITHMS",
    "ROUNDING_LEVERS",
    "FastDDPG",
    "FastTD3",
    "ReplaySample",
    "fast_algorithm",
]

EXACT_LEVERS = frozenset(
    {
        "sampling",
        "target",
        "actor_backward",
        "foreach_adam",
        "lean_adam",
        "foreach_polyak",
        "inference_mode",
        "batched_noise",
    }
)
"""The levers :class:`FastUpdates` pulls by default, each bit for bit SB3's numbers."""

ROUNDING_LEVERS = frozenset({"fused_adam", "lerp_polyak"})
"""Levers off by default: the same algorithm, other rounding: torch's fused Adam kernel (also
chosen by ``policy_kwargs: {optimizer_kwargs: {fused: true}}``), the Polyak update as one
``torch._foreach_lerp_``. Measured by ``perf/training_cpu.py``."""


class ReplaySample:
    """One replay batch as tensors: what SB3's ``ReplayBufferSamples`` holds for a plain
    ``ReplayBuffer`` (no n-step discounts)."""

    __slots__ = ("actions", "dones", "next_observations", "observations", "rewards")

    def __init__(
        self,
        observations: th.Tensor,
        actions: th.Tensor,
        next_observations: th.Tensor,
        dones: th.Tensor,
        rewards: th.Tensor,
    ) -> None:
        self.observations = observations
        self.actions = actions
        self.next_observations = next_observations
        self.dones = dones
        self.rewards = rewards


def sample_replay(buffer: ReplayBuffer, batch_size: int, device: th.device) -> ReplaySample | None:
    """SB3's ``ReplayBuffer.sample(batch_size)`` with the same random draws and values, or
    None where this shortcut does not apply (another buffer class, the memory-saving layout,
    dict observations): then call ``buffer.sample``.

    SB3 draws the rows with ``np.random.randint(0, upper)`` and the env slots with
    ``np.random.randint(0, n_envs)``; so does this, then gathers each field with one
    ``np.take`` on the buffer seen as ``(rows * n_envs, ...)``.
    """
    if type(buffer) is not ReplayBuffer or buffer.optimize_memory_usage:
        return None
    if not isinstance(buffer.observations, np.ndarray):
        return None
    upper_bound = buffer.buffer_size if buffer.full else buffer.pos
    batch_inds = np.random.randint(0, upper_bound, size=batch_size)  # noqa: NPY002 (SB3's draw)
    env_indices = np.random.randint(0, high=buffer.n_envs, size=(len(batch_inds),))  # noqa: NPY002
    flat = batch_inds * buffer.n_envs + env_indices

    def rows(array: np.ndarray) -> np.ndarray:
        return np.take(array.reshape(buffer.buffer_size * buffer.n_envs, *array.shape[2:]), flat, 0)

    dones = rows(buffer.dones) * (1 - rows(buffer.timeouts))
    fields = (
        rows(buffer.observations),
        rows(buffer.actions),
        rows(buffer.next_observations),
        dones.reshape(-1, 1),
        rows(buffer.rewards).reshape(-1, 1),
    )
    tensors = [th.from_numpy(field) for field in fields]
    if device.type != "cpu":
        tensors = [tensor.to(device) for tensor in tensors]
    return ReplaySample(*tensors)


def use_foreach(optimizer: th.optim.Optimizer, fused: bool = False) -> None:
    """Run ``optimizer``'s ``foreach`` implementation (``fused``: its fused kernel) where its
    kwargs chose none (torch's default then picks the single-tensor loop on CPU): the same
    arithmetic, fewer calls."""
    for group in optimizer.param_groups:
        if "foreach" in group and group["foreach"] is None and not group.get("fused"):
            if fused and "fused" in group:
                group["fused"] = True
            else:
                group["foreach"] = True


def zero_grad(optimizer: th.optim.Optimizer) -> None:
    """``optimizer.zero_grad()`` (``set_to_none``) without its hooks and profiling."""
    for group in optimizer.param_groups:
        for parameter in group["params"]:
            parameter.grad = None


def adam_step(optimizer: th.optim.Optimizer) -> None:
    """``optimizer.step()``; for a plain ``torch.optim.Adam`` (no AMSGrad, weight decay,
    maximize, capturable, differentiable or fused mode, no hooks, its state made by a first
    ``step``) the same arithmetic as torch's single-tensor Adam, op by op, with one
    ``torch._foreach_*`` call per op for all tensors and none of ``step``'s bookkeeping."""
    plain = (
        type(optimizer) is th.optim.Adam
        and not optimizer._optimizer_step_pre_hooks
        and not optimizer._optimizer_step_post_hooks
        and not _optimizer._global_optimizer_pre_hooks
        and not _optimizer._global_optimizer_post_hooks
    )
    groups = []
    for group in optimizer.param_groups if plain else ():
        params = [p for p in group["params"] if p.grad is not None]
        states = [optimizer.state[p] for p in params]
        if (
            group["amsgrad"]
            or group["maximize"]
            or group["capturable"]
            or group["differentiable"]
            or group.get("fused")
            or group.get("decoupled_weight_decay")
            or group["weight_decay"] != 0
            or not all(isinstance(group[key], float) for key in ("lr", "eps"))
            or not all(isinstance(beta, float) for beta in group["betas"])
            or any(len(state) == 0 for state in states)
            or any(p.grad.is_sparse or p.is_complex() for p in params)
        ):
            plain = False
            break
        groups.append((group, params, states))
    if not plain:
        optimizer.step()
        return
    with th.no_grad():
        for group, params, states in groups:
            if not params:
                continue
            grads = [p.grad for p in params]
            steps = [state["step"] for state in states]
            exp_avgs = [state["exp_avg"] for state in states]
            exp_avg_sqs = [state["exp_avg_sq"] for state in states]
            beta1, beta2 = group["betas"]
            lr, eps = group["lr"], group["eps"]
            # torch's _single_tensor_adam, per tensor: step += 1; exp_avg.lerp_(grad, 1 - b1);
            # exp_avg_sq.mul_(b2).addcmul_(grad, grad, value=1 - b2); denom =
            # (exp_avg_sq.sqrt() / (1 - b2**step) ** 0.5).add_(eps);
            # param.addcdiv_(exp_avg, denom, value=-lr / (1 - b1**step)).
            th._foreach_add_(steps, 1)
            th._foreach_lerp_(exp_avgs, grads, 1 - beta1)
            th._foreach_mul_(exp_avg_sqs, beta2)
            th._foreach_addcmul_(exp_avg_sqs, grads, grads, value=1 - beta2)
            counts = th.stack(steps).tolist()
            step_sizes = [-(lr / (1 - beta1**count)) for count in counts]
            denominators = th._foreach_sqrt(exp_avg_sqs)
            th._foreach_div_(denominators, [(1 - beta2**count) ** 0.5 for count in counts])
            th._foreach_add_(denominators, eps)
            th._foreach_addcdiv_(params, exp_avgs, denominators, step_sizes)


def _step(optimizer: th.optim.Optimizer) -> None:
    optimizer.step()


def _zero_grad(optimizer: th.optim.Optimizer) -> None:
    optimizer.zero_grad()


def foreach_polyak(
    sources: list[th.Tensor], targets: list[th.Tensor], tau: float, lerp: bool = False
) -> None:
    """SB3's ``polyak_update(sources, targets, tau)`` (``target.mul_(1 - tau)`` then
    ``add(target, source, alpha=tau)``) as two ``torch._foreach_*`` calls: the same values.
    ``lerp``: one ``torch._foreach_lerp_`` (other rounding, about 1e-7 relative)."""
    with th.no_grad():
        if lerp:
            th._foreach_lerp_(targets, sources, tau)
        else:
            th._foreach_mul_(targets, 1 - tau)
            th._foreach_add_(targets, sources, alpha=tau)


class FastUpdates:
    """The leaner ``train`` (and collection) of :class:`FastDDPG` / :class:`FastTD3`; mixed
    into a TD3 subclass (its attributes are TD3's).

    ``levers`` (a class attribute; an instance may set its own) names the levers pulled:
    :data:`EXACT_LEVERS` by default; any subset, plus :data:`ROUNDING_LEVERS`, for
    ``perf/training_cpu.py`` to measure each one's gain. Without a lever its part runs as in
    SB3's ``TD3.train``.
    """

    levers: ClassVar[frozenset[str]] = EXACT_LEVERS

    reset_every_timesteps: int | None = None
    """Periodic resets (Nikishin et al. 2022, "The Primacy Bias in Deep Reinforcement
    Learning"): the first ``train`` call at or after each multiple of this many timesteps
    (``num_timesteps``, counted from the run's start) first calls :meth:`reset_networks`.
    ``make_model`` sets it from ``reset_every_episodes: E`` as E joint episodes' timesteps;
    an instance attribute, so SB3 saves it with the model. None (the class's): no resets."""

    _reset_interval: int = 0
    """``num_timesteps // reset_every_timesteps`` at the last ``train`` call (saved as well)."""

    n_resets: int = 0
    """Resets so far (``train/n_resets`` in the log), saved with the model."""

    def _setup_learn(
        self,
        total_timesteps: int,
        callback: MaybeCallback = None,
        reset_num_timesteps: bool = True,
        tb_log_name: str = "run",
        progress_bar: bool = False,
    ) -> Any:
        result = super()._setup_learn(  # type: ignore[misc]
            total_timesteps, callback, reset_num_timesteps, tb_log_name, progress_bar
        )
        if reset_num_timesteps and self.reset_every_timesteps is not None:
            self._reset_interval = 0  # the count of timesteps starts again
        noise = getattr(self, "action_noise", None)
        if type(noise) is VectorizedActionNoise and "batched_noise" in self.levers:
            # SB3 wrapped the noise per slot just now (or it was loaded so): draw it at once.
            self.action_noise: ActionNoise | None = BatchedActionNoise.from_vectorized(noise)
        return result

    def predict(
        self, *args: Any, **kwargs: Any
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        # Collection and evaluation: no autograd bookkeeping at all (SB3 runs no_grad).
        if "inference_mode" not in self.levers:
            return super().predict(*args, **kwargs)  # type: ignore[misc]
        with th.inference_mode():
            return super().predict(*args, **kwargs)  # type: ignore[misc]

    def reset_networks(self) -> None:
        """Re-initialise the actor, the critics, their target networks and both optimizers'
        states; the replay buffer, the exploration noise and the step counters stay.

        The new parameters are those of a fresh policy built as SB3 built this one
        (``policy_class(observation_space, action_space, lr_schedule, **policy_kwargs)``),
        drawn from torch's generator, which the model's seed set: a seed means the same run.
        They are copied into the policy's own tensors, which the optimizers keep; each
        optimizer's state is cleared, so its next step is a first step (Adam's moments and
        step counts start again)."""
        model: Any = self  # a TD3: its attributes, not the mixin's
        fresh = model.policy_class(
            model.observation_space, model.action_space, model.lr_schedule, **model.policy_kwargs
        )
        model.policy.load_state_dict(fresh.state_dict())
        for optimizer in (model.actor.optimizer, model.critic.optimizer):
            optimizer.state.clear()
        self.n_resets += 1

    def _reset_if_due(self) -> None:
        """:meth:`reset_networks` at the first ``train`` call of a new interval of
        :attr:`reset_every_timesteps`; not before the first gradient step (nothing learnt
        yet) nor at the budget's last call (the model would end as good as untrained)."""
        model: Any = self
        assert self.reset_every_timesteps is not None
        interval = model.num_timesteps // self.reset_every_timesteps
        if interval > self._reset_interval:
            self._reset_interval = interval
            if model._n_updates > 0 and model.num_timesteps < model._total_timesteps:
                self.reset_networks()

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        model: Any = self  # a TD3: its attributes, not the mixin's
        if self.reset_every_timesteps is not None:
            self._reset_if_due()
        levers = self.levers
        model.policy.set_training_mode(True)
        actor, critic = model.actor, model.critic
        model._update_learning_rate([actor.optimizer, critic.optimizer])
        for optimizer in (actor.optimizer, critic.optimizer):
            if levers & {"foreach_adam", "fused_adam"}:
                use_foreach(optimizer, fused="fused_adam" in levers)
        actor_params = [p for p in actor.parameters() if p.requires_grad]
        online = [*critic.parameters(), *actor.parameters()]
        targets = [*model.critic_target.parameters(), *model.actor_target.parameters()]
        stats = (
            (model.critic_batch_norm_stats, model.critic_batch_norm_stats_target),
            (model.actor_batch_norm_stats, model.actor_batch_norm_stats_target),
        )
        noise_clip, noise_std = model.target_noise_clip, model.target_policy_noise
        fast_sampling = "sampling" in levers and model._vec_normalize_env is None
        fast_target = "target" in levers
        actor_inputs = actor_params if "actor_backward" in levers and actor_params else None
        polyak = levers & {"foreach_polyak", "lerp_polyak"}
        lean = "lean_adam" in levers and "fused_adam" not in levers
        step: Callable[[th.optim.Optimizer], Any] = adam_step if lean else _step
        clear: Callable[[th.optim.Optimizer], Any] = zero_grad if lean else _zero_grad
        device = model.device
        actor_losses, critic_losses = [], []
        for _ in range(gradient_steps):
            model._n_updates += 1
            data: Any = None
            if fast_sampling:
                data = sample_replay(model.replay_buffer, batch_size, device)
            discounts: Any = model.gamma
            if data is None:
                data = model.replay_buffer.sample(batch_size, env=model._vec_normalize_env)
                if data.discounts is not None:
                    discounts = data.discounts
            with th.no_grad():
                # SB3 draws the target-policy noise on a copy of the actions: the same draw.
                noise = th.empty_like(data.actions).normal_(0, noise_std)
                next_actions = model.actor_target(data.next_observations)
                if noise_clip != 0 or not fast_target:
                    # (With a clip of 0 the noise is +-0, which adds nothing.)
                    next_actions = next_actions + noise.clamp(-noise_clip, noise_clip)
                next_actions = next_actions.clamp(-1, 1)
                next_q = model.critic_target(data.next_observations, next_actions)
                if len(next_q) == 1 and fast_target:
                    next_q_values = next_q[0]
                else:
                    next_q_values, _ = th.min(th.cat(next_q, dim=1), dim=1, keepdim=True)
                target_q = data.rewards + (1 - data.dones) * discounts * next_q_values

            current_q = critic(data.observations, data.actions)
            critic_loss = sum(F.mse_loss(q, target_q) for q in current_q)
            assert isinstance(critic_loss, th.Tensor)
            critic_losses.append(critic_loss.detach())
            clear(critic.optimizer)
            critic_loss.backward()
            step(critic.optimizer)

            if model._n_updates % model.policy_delay == 0:
                actor_loss = -critic.q1_forward(data.observations, actor(data.observations)).mean()
                actor_losses.append(actor_loss.detach())
                clear(actor.optimizer)
                # Only the actor's gradients: the critic's would be zeroed unread.
                actor_loss.backward(inputs=actor_inputs)
                step(actor.optimizer)
                if polyak:
                    foreach_polyak(online, targets, model.tau, lerp="lerp_polyak" in polyak)
                else:
                    polyak_update(critic.parameters(), model.critic_target.parameters(), model.tau)
                    polyak_update(actor.parameters(), model.actor_target.parameters(), model.tau)
                for sources, copies in stats:
                    if sources:
                        polyak_update(sources, copies, 1.0)

        model.logger.record("train/n_updates", model._n_updates, exclude="tensorboard")
        if self.reset_every_timesteps is not None:
            model.logger.record("train/n_resets", self.n_resets, exclude="tensorboard")
        if actor_losses:
            model.logger.record("train/actor_loss", np.mean(th.stack(actor_losses).tolist()))
        model.logger.record("train/critic_loss", np.mean(th.stack(critic_losses).tolist()))


class FastDDPG(FastUpdates, DDPG):
    """SB3's DDPG with :class:`FastUpdates`' leaner ``train``: the same run, less CPU."""


class FastTD3(FastUpdates, TD3):
    """SB3's TD3 with :class:`FastUpdates`' leaner ``train``: the same run, less CPU."""


FAST_ALGORITHMS: dict[type[BaseAlgorithm], type[BaseAlgorithm]] = {DDPG: FastDDPG, TD3: FastTD3}
"""The SB3 algorithm class each fast class replaces."""


def fast_algorithm(algorithm: type[BaseAlgorithm]) -> type[BaseAlgorithm]:
    """The fast class of ``algorithm`` (:data:`FAST_ALGORITHMS`), or ``algorithm`` itself."""
    return FAST_ALGORITHMS.get(algorithm, algorithm)
