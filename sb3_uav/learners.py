"""The learners sb3-uav trains, their default hyperparameters, and SB3 kwargs from YAML data.

A learner is an SB3 algorithm, a policy and the observation view it needs: ``local`` (each
slot sees its local observation), ``joint`` (each slot also sees its neighbours', for CADTC)
or ``centralized`` (one slot sees all agents, for MADDPG).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from importlib import resources
from typing import Any

import numpy as np
import yaml
from stable_baselines3 import DDPG, TD3
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise
from torch import nn

from sb3_uav.cadtc import CADTCnoSCPolicy, CADTCPolicy
from sb3_uav.maddpg import MADDPG, MATD3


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
    """``base`` updated by ``changes``, recursing into nested mappings (``policy_kwargs``)."""
    merged = copy.deepcopy(base)
    for key, value in changes.items():
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = merge_hyperparams(merged[key], value)
        else:
            merged[key] = copy.deepcopy(value)
    return merged


_ACTIVATIONS = {"relu": nn.ReLU, "tanh": nn.Tanh, "elu": nn.ELU, "leaky_relu": nn.LeakyReLU}
_NOISES = {"normal": NormalActionNoise, "ornstein_uhlenbeck": OrnsteinUhlenbeckActionNoise}


def sb3_kwargs(hyperparams: dict[str, Any], action_dim: int = 2) -> dict[str, Any]:
    """Turn hyperparameter data into SB3 constructor kwargs.

    ``action_noise: {type: normal|ornstein_uhlenbeck, sigma: s}`` becomes an action-noise
    object and ``policy_kwargs.activation_fn: relu|tanh|elu|leaky_relu`` a torch module class;
    everything else passes through unchanged.
    """
    kwargs = copy.deepcopy(hyperparams)
    noise = kwargs.pop("action_noise", None)
    if noise is not None:
        if not isinstance(noise, dict) or noise.get("type") not in _NOISES:
            raise ValueError(
                f"action_noise must be a mapping with type in {sorted(_NOISES)}, got {noise!r}"
            )
        sigma = float(noise.get("sigma", 0.1))
        if sigma < 0:
            raise ValueError(f"action_noise.sigma must be >= 0, got {sigma}")
        kwargs["action_noise"] = _NOISES[noise["type"]](
            mean=np.zeros(action_dim), sigma=sigma * np.ones(action_dim)
        )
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
