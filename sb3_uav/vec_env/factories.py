"""Factories of the training VecEnvs: one per view, and the one a learner trains on."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any, Protocol

from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv

from sb3_uav.envs import UAVAoIConfig, uav_aoi_v0
from sb3_uav.envs.target_actions import DEFAULT_NUM_SPEEDS, target_action_space
from sb3_uav.envs.uav_aoi.message_channel import MessageChannel
from sb3_uav.envs.uav_aoi.uav_aoi import resolve_config
from sb3_uav.envs.validation import check_positive_int

from .target_actions import TargetActions
from .uav_vec_env import UAVVecEnv
from .views import JointView, LocalView, SlotView

if TYPE_CHECKING:
    from pettingzoo import ParallelEnv


class ReadsView(Protocol):
    """What the factories need of a learner (``sb3_uav.learners.registry.Learner``): its name and
    the
    view of the slots it trains on."""

    @property
    def name(self) -> str: ...

    @property
    def view(self) -> type[SlotView]: ...

    @property
    def actions(self) -> str: ...


__all__ = [
    "check_message_channel",
    "learner_action_space",
    "make_cadtc_vec_env",
    "make_centralized_vec_env",
    "make_uav_vec_env",
    "make_vec_env",
    "make_view",
]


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
    check_positive_int(n_envs, "n_envs")
    config = resolve_config(config, overrides)
    if pettingzoo_wrapper is not None:
        from .pettingzoo_bridge import pettingzoo_vec_env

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
    check_positive_int(n_envs, "n_envs")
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
    check_positive_int(n_envs, "n_envs")
    config = resolve_config(config, overrides)
    return UAVVecEnv(
        config, n_envs, "centralized", seed=seed, monitor=monitor, render_mode=render_mode
    )


def make_vec_env(
    learner: ReadsView,
    config: UAVAoIConfig,
    n_envs: int,
    seed: int | None,
    message_channel: MessageChannel | None = None,
    with_state: bool = False,
) -> VecEnv:
    """The training VecEnv of ``learner``'s observation view (:func:`make_view`), acting with
    target actions (:class:`TargetActions`) when ``learner.actions == "targets"``."""
    view = make_view(learner, config, message_channel, with_state)
    env = UAVVecEnv(config, n_envs, view, seed=seed)
    return TargetActions(env, DEFAULT_NUM_SPEEDS) if learner.actions == "targets" else env


def learner_action_space(learner: ReadsView, view: SlotView) -> spaces.Box | spaces.MultiDiscrete:
    """One slot's action space of ``learner`` on ``view``: the view's velocities, or the
    target actions of :class:`TargetActions` when ``learner.actions == "targets"``."""
    if learner.actions == "targets":
        return target_action_space(view.config, DEFAULT_NUM_SPEEDS)
    return view.action_space


def make_view(
    learner: ReadsView,
    config: UAVAoIConfig,
    message_channel: MessageChannel | None = None,
    with_state: bool = False,
) -> SlotView:
    """``learner``'s observation view (``learner.view``) of ``config``, with
    ``message_channel`` on the joint view's messages when given and each observation followed
    by the global state when ``with_state`` (a critic that sees the state).

    :raises ValueError: a message channel or the state for a learner whose view has none.
    """
    check_message_channel(learner, message_channel)
    if with_state and not issubclass(learner.view, LocalView):
        raise ValueError(
            f"a critic that sees the global state needs a per-agent learner; {learner.name} "
            f"reads the {learner.view.name} view"
        )
    if message_channel is not None:
        return JointView(config, message_channel, with_state=with_state)
    if with_state:
        return learner.view(config, with_state=True)  # type: ignore[call-arg]
    return learner.view(config)


def check_message_channel(learner: ReadsView, message_channel: MessageChannel | None) -> None:
    """ValueError unless ``message_channel`` is None or ``learner`` reads the joint view, the
    one whose observations carry messages.

    :param learner: the learner trained.
    :param message_channel: the training env's message channel, if any.
    """
    if message_channel is not None and learner.view is not JointView:
        raise ValueError(
            "message_channel (--message-loss/--message-delay/--message-noise) applies to "
            f"learners that read the joint view (cadtc, cadtc-nosc); {learner.name} reads the "
            f"{learner.view.name} view and exchanges no messages"
        )
