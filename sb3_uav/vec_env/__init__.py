"""Native SB3 VecEnvs over the batched core: one ``UAVAoIBatch`` steps every env copy at once.

:class:`UAVVecEnv` runs ``sb3_uav.envs.UAVAoIBatch(config, n_envs)`` (B copies x N UAVs, one numpy
call per step) as an SB3 ``VecEnv``. A :class:`SlotView` says what one VecEnv slot sees:

- ``"local"`` (:class:`LocalView`, parameter sharing): one slot per (copy, UAV), slot ``s`` is
  UAV ``s % N`` of copy ``s // N``; observation = that UAV's local observation, reward = the
  reward it is trained on, ``info["agent_reward"]`` of the core (the team reward, or its
  difference reward when ``config.reward_mode == "difference"``);
- ``"joint"`` (:class:`JointView`, CADTC): the same slots and rewards, observation = the joint
  observation (own, nearest neighbours' local observations, validity mask; see
  ``sb3_uav.envs.uav_aoi.joint_observation``);
- ``"centralized"`` (:class:`CentralizedView`, MADDPG): one slot per copy, observation
  ``(N, d)`` (row n = UAV n's local observation), action ``(N, 2)``, reward = the team reward.

:func:`make_uav_vec_env`, :func:`make_cadtc_vec_env` and :func:`make_centralized_vec_env` build
them. Any other PettingZoo ParallelEnv goes through the generic SuperSuit bridge,
:func:`sb3_uav.pettingzoo_vec_env` (:mod:`sb3_uav.vec_env.pettingzoo_bridge`, loaded on first
use: it imports SuperSuit), which is also what ``make_uav_vec_env(pettingzoo_wrapper=...)`` uses.

Modules: ``views`` (the slot views), ``uav_vec_env`` (the VecEnv and its env copies),
``factories`` (one per view, and the one a learner trains on), ``slots`` (bookkeeping shared
with the bridge), ``pettingzoo_bridge``, ``target_actions`` (:class:`TargetActions`: the
target action space, an observed SN or hover and a speed, over any per-agent view).
"""

from .factories import (
    check_message_channel,
    learner_action_space,
    make_cadtc_vec_env,
    make_centralized_vec_env,
    make_uav_vec_env,
    make_vec_env,
    make_view,
)
from .target_actions import TargetActions
from .uav_vec_env import EnvCopy, UAVVecEnv
from .views import VIEWS, CentralizedView, JointView, LocalView, SlotView

__all__ = [
    "VIEWS",
    "CentralizedView",
    "EnvCopy",
    "JointView",
    "LocalView",
    "SlotView",
    "TargetActions",
    "UAVVecEnv",
    "check_message_channel",
    "learner_action_space",
    "make_cadtc_vec_env",
    "make_centralized_vec_env",
    "make_uav_vec_env",
    "make_vec_env",
    "make_view",
]
