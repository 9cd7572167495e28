"""The learners sb3-uav trains, their default hyperparameters, and SB3 kwargs from YAML data.

A learner is an SB3 algorithm, a policy and the observation view it needs: ``local`` (each
slot sees its local observation), ``joint`` (each slot also sees its neighbours', for CADTC)
or ``centralized`` (one slot sees all agents, for MADDPG).
"""

from __future__ import annotations

import copy
import math
import numbers
from dataclasses import dataclass
from importlib import resources
from typing import Any

import numpy as np
import yaml
from stable_baselines3 import DDPG, TD3
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.noise import (
    ActionNoise,
    NormalActionNoise,
    OrnsteinUhlenbeckActionNoise,
)
from torch import nn

from sb3_uav.cadtc import CADTCnoSCPolicy, CADTCPolicy
from sb3_uav.maddpg import MADDPG, MATD3
from sb3_uav.noise import ScheduledActionNoise


@dataclass(frozen=True)
class Learner:
    """How to build one learner.

    :param name: CLI name (``--algo``).
    :param algorithm: the SB3 algorithm class.
    :param policy: policy class or SB3 alias.
    :param observation: ``"local"``, ``"joint"`` or ``"centralized"``.
    :param description: one line for ``--help`` and tables.
    """

    name: str
    algorithm: type[BaseAlgorithm]
    policy: type | str
    observation: str
    description: str


LEARNERS: dict[str, Learner] = {
    # CADTC's Algorithm 1 is a DDPG update (one critic, no target smoothing); only the actor
    # differs from the DDPG baseline, which isolates the effect of communication.
    "cadtc": Learner("cadtc", DDPG, CADTCPolicy, "joint", "CADTC (DDPG + messages, skip)"),
    "cadtc-nosc": Learner(
        "cadtc-nosc", DDPG, CADTCnoSCPolicy, "joint", "CADTC without skip connection"
    ),
    "ddpg": Learner("ddpg", DDPG, "MlpPolicy", "local", "DDPG, shared independent learners"),
    "td3": Learner("td3", TD3, "MlpPolicy", "local", "TD3, shared independent learners"),
    "maddpg": Learner(
        "maddpg", MADDPG, "MlpPolicy", "centralized", "MADDPG, centralized critic, shared"
    ),
    "matd3": Learner("matd3", MATD3, "MlpPolicy", "centralized", "MATD3 (MADDPG + TD3 tricks)"),
}


def register_learner(learner: Learner) -> None:
    """Add a learner (used by algorithm packages such as sb3_uav.maddpg)."""
    LEARNERS[learner.name] = learner


def get_learner(name: str) -> Learner:
    """The learner called ``name``; ValueError listing the known ones otherwise."""
    if name not in LEARNERS:
        raise ValueError(f"unknown learner {name!r}; choose from {sorted(LEARNERS)}")
    return LEARNERS[name]


def default_hyperparams(name: str) -> dict[str, Any]:
    """A fresh copy of the default hyperparameters (sb3_uav/hyperparams/defaults.yaml)."""
    get_learner(name)
    text = resources.files("sb3_uav").joinpath("hyperparams/defaults.yaml").read_text()
    defaults = yaml.safe_load(text)
    return copy.deepcopy(defaults.get(name, defaults["common"]))


def load_hyperparams(path: str) -> dict[str, Any]:
    """Read a hyperparameter YAML file: a mapping of SB3 constructor kwargs (data only)."""
    with open(path, encoding="utf-8") as handle:
        values = yaml.safe_load(handle) or {}
    if not isinstance(values, dict):
        raise ValueError(f"{path}: a hyperparameter file must hold a mapping, got {type(values)}")
    return values


def merge_hyperparams(base: dict[str, Any], changes: dict[str, Any]) -> dict[str, Any]:
    """``base`` updated by ``changes``, recursing into nested mappings (``policy_kwargs``).

    The update-to-data ratio is given one way: ``changes`` that set ``train_freq`` or
    ``gradient_steps`` drop ``base``'s ``updates_per_episode``, and ``changes`` that set
    ``updates_per_episode`` drop ``base``'s ``train_freq`` and ``gradient_steps``.
    """
    merged = copy.deepcopy(base)
    if {"train_freq", "gradient_steps"} & set(changes):
        merged.pop("updates_per_episode", None)
    if "updates_per_episode" in changes:
        merged.pop("train_freq", None)
        merged.pop("gradient_steps", None)
    for key, value in changes.items():
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = merge_hyperparams(merged[key], value)
        else:
            merged[key] = copy.deepcopy(value)
    return merged


_ACTIVATIONS = {"relu": nn.ReLU, "tanh": nn.Tanh, "elu": nn.ELU, "leaky_relu": nn.LeakyReLU}
_NOISES = {"normal": NormalActionNoise, "ornstein_uhlenbeck": OrnsteinUhlenbeckActionNoise}


def sb3_kwargs(
    hyperparams: dict[str, Any],
    action_shape: tuple[int, ...] = (2,),
    env_copies: int = 1,
    episode_length: int = 25,
) -> dict[str, Any]:
    """Turn hyperparameter data into SB3 constructor kwargs.

    - ``action_noise: {type: normal|ornstein_uhlenbeck, sigma: s}`` becomes an action-noise
      object of shape ``action_shape``; with ``decay_episodes: E`` (and optionally
      ``initial_scale``, default 1, and ``final_scale``, default 0) its scale falls linearly
      over the first E joint episodes (:class:`sb3_uav.noise.ScheduledActionNoise`), the
      authors' schedule.
    - ``updates_per_episode: u`` sets the update-to-data ratio in joint episodes: one SB3
      ``train`` call every ``episode_length`` vector steps (every env copy has then finished
      one episode) with ``round(u * env_copies)`` gradient steps, i.e. u batch updates per
      joint episode whatever the number of copies (the authors' regime is u = 1). It replaces
      ``train_freq`` / ``gradient_steps``, which may not be given with it (``null`` unsets
      it, as the paper-literal regime file does).
    - ``policy_kwargs.activation_fn: relu|tanh|elu|leaky_relu`` becomes a torch module class.

    Everything else passes through unchanged.

    :param hyperparams: the resolved hyperparameters (YAML data).
    :param action_shape: shape of one VecEnv slot's action: ``(2,)`` per UAV, ``(N, 2)`` for
        the centralized view.
    :param env_copies: scenario copies stepped in parallel (the ``n_envs`` of training).
    :param episode_length: slots per episode (``config.episode_length``).
    """
    kwargs = copy.deepcopy(hyperparams)
    noise = kwargs.pop("action_noise", None)
    if noise is not None:
        kwargs["action_noise"] = _action_noise(noise, action_shape, env_copies, episode_length)
    updates = kwargs.pop("updates_per_episode", None)
    if updates is not None:
        clash = sorted({"train_freq", "gradient_steps"} & set(kwargs))
        if clash:
            raise ValueError(f"updates_per_episode replaces {clash}: give one or the other")
        if isinstance(updates, bool) or not isinstance(updates, numbers.Real) or updates <= 0:
            raise ValueError(f"updates_per_episode must be a number > 0, got {updates!r}")
        kwargs["train_freq"] = (int(episode_length), "step")
        kwargs["gradient_steps"] = max(1, round(updates * env_copies))
    policy_kwargs = kwargs.get("policy_kwargs") or {}
    activation = policy_kwargs.get("activation_fn")
    if isinstance(activation, str):
        if activation not in _ACTIVATIONS:
            raise ValueError(
                f"policy_kwargs.activation_fn must be one of {sorted(_ACTIVATIONS)}, "
                f"got {activation!r}"
            )
        policy_kwargs["activation_fn"] = _ACTIVATIONS[activation]
    if policy_kwargs:
        kwargs["policy_kwargs"] = policy_kwargs
    return kwargs


_NOISE_KEYS = {"type", "sigma", "decay_episodes", "initial_scale", "final_scale"}


def _action_noise(
    noise: Any, action_shape: tuple[int, ...], env_copies: int, episode_length: int
) -> ActionNoise:
    """The ActionNoise described by an ``action_noise`` mapping (see ``sb3_kwargs``)."""
    if not isinstance(noise, dict) or noise.get("type") not in _NOISES:
        raise ValueError(
            f"action_noise must be a mapping with type in {sorted(_NOISES)}, got {noise!r}"
        )
    unknown = sorted(set(noise) - _NOISE_KEYS)
    if unknown:
        raise ValueError(f"action_noise: unknown key(s) {unknown}; known: {sorted(_NOISE_KEYS)}")
    sigma = float(noise.get("sigma", 0.1))
    if not np.isfinite(sigma) or sigma < 0:
        raise ValueError(f"action_noise.sigma must be a finite number >= 0, got {sigma}")
    base = _NOISES[noise["type"]](mean=np.zeros(action_shape), sigma=np.full(action_shape, sigma))
    decay_episodes = noise.get("decay_episodes")
    if decay_episodes is None:
        return base
    if (
        isinstance(decay_episodes, bool)
        or not isinstance(decay_episodes, numbers.Real)
        or decay_episodes <= 0
    ):
        raise ValueError(f"action_noise.decay_episodes must be > 0, got {decay_episodes!r}")
    # One noise call per vector step; each vector step advances every copy by one slot.
    decay_steps = max(1, math.ceil(decay_episodes * episode_length / env_copies))
    return ScheduledActionNoise(
        base,
        decay_steps,
        initial_scale=float(noise.get("initial_scale", 1.0)),
        final_scale=float(noise.get("final_scale", 0.0)),
    )
