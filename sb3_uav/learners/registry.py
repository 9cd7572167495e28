"""The learners sb3-uav trains and their default hyperparameters: the registry.

A learner is an SB3 algorithm, a policy and the observation view it needs (a
:class:`sb3_uav.vec_env.SlotView`): ``LocalView`` (each slot sees its local observation),
``JointView`` (each slot also sees its neighbours', for CADTC) or ``CentralizedView`` (one
slot sees all agents, for MADDPG). Adding a learner is one :data:`LEARNERS` entry; its
defaults are a section of ``sb3_uav/hyperparams/defaults.yaml``.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import yaml
from sb3_contrib import TQC
from stable_baselines3 import DDPG, PPO, TD3
from stable_baselines3.common.base_class import BaseAlgorithm

from sb3_uav.cadtc import CADTCActorCriticPolicy, CADTCnoSCPolicy, CADTCPolicy
from sb3_uav.envs.config import UAVAoIConfig
from sb3_uav.files import read_yaml_mapping
from sb3_uav.maddpg import MADDPG, MATD3
from sb3_uav.mappo import MAPPOPolicy
from sb3_uav.vec_env import CentralizedView, JointView, LocalView, SlotView


@dataclass(frozen=True)
class Learner:
    """How to build one learner.

    :param name: CLI name (``--algo``).
    :param algorithm: the SB3 algorithm class.
    :param policy: policy class or SB3 alias.
    :param view: the observation view its VecEnv gives a slot (``LocalView``, ``JointView``
        or ``CentralizedView`` of :mod:`sb3_uav.vec_env`): the env training builds, the
        slots per env copy and the evaluation input all follow from it.
    :param description: one line for ``--help`` and tables.
    :param actions: ``"velocity"`` (each UAV's normalised velocity, the default) or
        ``"targets"`` (an observed SN or hover and a speed, flown by a fixed controller:
        :class:`sb3_uav.vec_env.TargetActions`).
    """

    name: str
    algorithm: type[BaseAlgorithm]
    policy: type | str
    view: type[SlotView]
    description: str
    actions: str = "velocity"


LEARNERS: dict[str, Learner] = {
    # CADTC's Algorithm 1 is a DDPG update (one critic, no target smoothing); only the actor
    # differs from the DDPG baseline, which isolates the effect of communication.
    "cadtc": Learner("cadtc", DDPG, CADTCPolicy, JointView, "CADTC (DDPG + messages, skip)"),
    "cadtc-nosc": Learner(
        "cadtc-nosc", DDPG, CADTCnoSCPolicy, JointView, "CADTC without skip connection"
    ),
    "ddpg": Learner("ddpg", DDPG, "MlpPolicy", LocalView, "DDPG, shared independent learners"),
    "td3": Learner("td3", TD3, "MlpPolicy", LocalView, "TD3, shared independent learners"),
    # sb3-contrib's TQC (distributional critics, truncated quantiles) on DDPG's local view.
    "tqc": Learner("tqc", TQC, "MlpPolicy", LocalView, "TQC, shared independent learners"),
    "maddpg": Learner(
        "maddpg", MADDPG, "MlpPolicy", CentralizedView, "MADDPG, centralized critic, shared"
    ),
    "matd3": Learner("matd3", MATD3, "MlpPolicy", CentralizedView, "MATD3 (MADDPG + TD3 tricks)"),
    # On-policy baselines (Yu et al.): SB3's PPO with parameter sharing over the same slots.
    "ippo": Learner("ippo", PPO, "MlpPolicy", LocalView, "IPPO: PPO, shared independent learners"),
    "mappo": Learner(
        "mappo", PPO, MAPPOPolicy, LocalView, "MAPPO: PPO, value function on the global state"
    ),
    # The same learners acting in the target action space: an observed SN or hover, a speed.
    "ippo-targets": Learner(
        "ippo-targets", PPO, "MlpPolicy", LocalView, "IPPO with target actions", "targets"
    ),
    "mappo-targets": Learner(
        "mappo-targets", PPO, MAPPOPolicy, LocalView, "MAPPO with target actions", "targets"
    ),
    "cadtc-ppo-targets": Learner(
        "cadtc-ppo-targets",
        PPO,
        CADTCActorCriticPolicy,
        JointView,
        "PPO on CADTC's message features, target actions",
        "targets",
    ),
}


def slots_per_env(learner: Learner, config: UAVAoIConfig) -> int:
    """VecEnv slots per env copy: N for the per-agent views, 1 for the centralized one.

    It is also the learner's SB3 timesteps per env step (one per slot), the one conversion of
    the env-step budgets of ``sb3-uav train``, ``tune`` and ``benchmark``.
    """
    return learner.view(config).slots_per_copy


def reads_state(hyperparams: dict[str, Any]) -> bool:
    """Whether resolved ``hyperparams`` give the critic the global state
    (``policy_kwargs.critic_observation: state``): the training VecEnv's observations then
    end with it (``make_vec_env(..., with_state=True)``)."""
    policy_kwargs = hyperparams.get("policy_kwargs") or {}
    return isinstance(policy_kwargs, dict) and policy_kwargs.get("critic_observation") == "state"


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


BUILTIN_HYPERPARAMS = ("tuned",)
"""Names ``--hyperparams`` takes besides a file: ``tuned`` is
``sb3_uav/hyperparams/tuned/<algo>.yaml``, the best trial of the learner's shipped study."""


def load_hyperparams(path: str | Path, algo: str | None = None) -> dict[str, Any]:
    """Read a hyperparameter YAML file: a mapping of SB3 constructor kwargs (data only).

    :param path: the file, or a name of :data:`BUILTIN_HYPERPARAMS` (with ``algo``) when no
        file of that name exists.
    :param algo: the learner, for a built-in name.
    :raises ValueError: the file cannot be read, is not YAML or holds no mapping; a built-in
        name for a learner without that set.
    """
    if str(path) in BUILTIN_HYPERPARAMS and not Path(path).exists() and algo is not None:
        shipped = resources.files("sb3_uav") / "hyperparams" / str(path) / f"{algo}.yaml"
        if not shipped.is_file():
            raise ValueError(f"--hyperparams {path}: no {path} hyperparameters for {algo}")
        return read_yaml_mapping(Path(str(shipped)), f"the {path} hyperparameters of {algo}")
    return read_yaml_mapping(path, "hyperparameter file")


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
