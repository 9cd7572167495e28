"""The learners sb3-uav trains, their default hyperparameters, and SB3 kwargs from YAML data.

A learner is an SB3 algorithm, a policy and the observation view it needs (a
:class:`sb3_uav.vec_env.SlotView`): ``LocalView`` (each slot sees its local observation),
``JointView`` (each slot also sees its neighbours', for CADTC) or ``CentralizedView`` (one
slot sees all agents, for MADDPG). Adding a learner is one :data:`LEARNERS` entry.
``make_model(name, ...)`` builds one as a stock SB3 model with the project's defaults, the
same one ``sb3-uav train`` trains.
"""

from __future__ import annotations

import copy
import difflib
import inspect
import math
import numbers
from collections.abc import Callable, Collection, Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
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
from stable_baselines3.common.vec_env import VecEnv
from torch import nn

from sb3_uav.cadtc import CADTCnoSCPolicy, CADTCPolicy
from sb3_uav.envs.config import UAVAoIConfig
from sb3_uav.envs.validation import check_positive_int
from sb3_uav.files import read_yaml_mapping
from sb3_uav.maddpg import MADDPG, MATD3
from sb3_uav.noise import ScheduledActionNoise
from sb3_uav.vec_env import CentralizedView, JointView, LocalView, SlotView, make_vec_env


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
    """

    name: str
    algorithm: type[BaseAlgorithm]
    policy: type | str
    view: type[SlotView]
    description: str


LEARNERS: dict[str, Learner] = {
    # CADTC's Algorithm 1 is a DDPG update (one critic, no target smoothing); only the actor
    # differs from the DDPG baseline, which isolates the effect of communication.
    "cadtc": Learner("cadtc", DDPG, CADTCPolicy, JointView, "CADTC (DDPG + messages, skip)"),
    "cadtc-nosc": Learner(
        "cadtc-nosc", DDPG, CADTCnoSCPolicy, JointView, "CADTC without skip connection"
    ),
    "ddpg": Learner("ddpg", DDPG, "MlpPolicy", LocalView, "DDPG, shared independent learners"),
    "td3": Learner("td3", TD3, "MlpPolicy", LocalView, "TD3, shared independent learners"),
    "maddpg": Learner(
        "maddpg", MADDPG, "MlpPolicy", CentralizedView, "MADDPG, centralized critic, shared"
    ),
    "matd3": Learner("matd3", MATD3, "MlpPolicy", CentralizedView, "MATD3 (MADDPG + TD3 tricks)"),
}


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


def load_hyperparams(path: str | Path) -> dict[str, Any]:
    """Read a hyperparameter YAML file: a mapping of SB3 constructor kwargs (data only).

    :raises ValueError: the file cannot be read, is not YAML or holds no mapping.
    """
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


# Keys of the hyperparameter data that are this project's, not an SB3 constructor's:
# ``sb3_kwargs`` turns them into SB3 arguments.
PROJECT_KEYS = ("action_noise", "updates_per_episode", "imitation")
# Constructor arguments the caller supplies itself, never hyperparameter data.
_POSITIONAL = {
    "algorithm": ("self", "policy", "env"),
    "policy": ("self", "observation_space", "action_space", "lr_schedule"),
    "extractor": ("self", "observation_space"),
}


def validate_hyperparams(
    algo_name: str, hyperparams: Mapping[str, Any], reserved: Collection[str] = ()
) -> None:
    """Check hyperparameter data before a model is built, so a typo in a YAML file ends in
    one clear message instead of an SB3 or torch traceback (or a silently ignored key).

    - every top-level key is an argument of the learner's algorithm constructor
      (``inspect.signature``, following ``**kwargs`` to the base classes) or one of
      :data:`PROJECT_KEYS`;
    - ``policy_kwargs`` keys are arguments of the policy class (an SB3 alias such as
      ``"MlpPolicy"`` resolved through ``policy_aliases``), ``features_extractor_kwargs`` keys
      arguments of the features extractor (``policy_kwargs.features_extractor_class`` or the
      policy's default);
    - values SB3 would reject late or obscurely: ``learning_rate`` a number > 0 or a schedule
      (callable), ``batch_size``/``buffer_size`` integers >= 1, ``gamma``/``tau`` in [0, 1],
      ``train_freq`` ``n`` or ``[n, "step"|"episode"]``, ``action_noise``'s fields, ...;
      ``updates_per_episode`` together with ``train_freq``/``gradient_steps``.

    :param algo_name: the learner (``LEARNERS``: cadtc, ddpg, ...).
    :param hyperparams: the data (the defaults merged with a ``--hyperparams`` file); ``None``
        values are accepted where SB3 takes None.
    :param reserved: keys the caller passes to the constructor itself (``seed``,
        ``device``, ... in ``sb3_uav.training.build_model``): giving them here is an error.
    :raises ValueError: naming each faulty key as a dotted path (``policy_kwargs.net_arch``)
        and, for an unknown key, the closest known ones.
    """
    learner = get_learner(algo_name)
    if not isinstance(hyperparams, Mapping):
        raise ValueError(
            f"hyperparameters of {algo_name} must be a mapping, got {type(hyperparams).__name__}"
        )
    problems: list[str] = []
    known = _constructor_keys(learner.algorithm, "algorithm") | set(PROJECT_KEYS)
    for key in hyperparams:
        if key in reserved:
            problems.append(
                f"hyperparameter {key!r} is given by sb3-uav itself (its own option), "
                "not by the hyperparameters: remove it"
            )
        elif key in _POSITIONAL["algorithm"]:
            problems.append(
                f"hyperparameter {key!r} is set by the learner {algo_name!r}, not by the "
                "hyperparameters"
            )
        elif key not in known:
            problems.append(_unknown(key, key, known, learner.algorithm.__name__))
    for key, check in _VALUE_CHECKS.items():
        if key in hyperparams and hyperparams[key] is not None:
            problem = check(hyperparams[key])
            if problem:
                problems.append(
                    f"hyperparameter {key!r} must be {problem}, got {hyperparams[key]!r}"
                )
    if hyperparams.get("updates_per_episode") is not None:
        clash = sorted({"train_freq", "gradient_steps"} & set(hyperparams))
        if clash:
            problems.append(f"updates_per_episode replaces {clash}: give one or the other")
    problems += _noise_problems(hyperparams.get("action_noise"))
    problems += _imitation_problems(learner, hyperparams.get("imitation"))
    policy_kwargs = hyperparams.get("policy_kwargs")
    if policy_kwargs is not None:
        problems += _policy_kwargs_problems(learner, policy_kwargs)
    if problems:
        raise ValueError(f"hyperparameters of {algo_name}: " + "; ".join(problems))


def _imitation_problems(learner: Learner, imitation: Any) -> list[str]:
    """What is wrong with an ``imitation`` mapping (``sb3_uav.imitation.ImitationSpec``)."""
    if imitation is None:
        return []
    if learner.view is CentralizedView:
        return [f"imitation warm-starts the per-agent learners only, not {learner.name}"]
    # Imported here: the spec lives with the code that runs it, which needs torch.
    from sb3_uav.imitation import ImitationSpec

    try:
        ImitationSpec.from_mapping(imitation)
    except (TypeError, ValueError) as error:
        return [f"hyperparameter {error}"]
    return []


def _constructor_keys(cls: type, role: str) -> set[str]:
    """Keyword arguments of ``cls``'s constructor, following ``**kwargs`` up its bases (how
    MATD3 and CADTCnoSCPolicy forward theirs), less those the caller supplies and private
    ones (``_init_setup_model``)."""
    return {name for name in _constructor_parameters(cls) if not name.startswith("_")} - set(
        _POSITIONAL[role]
    )


def _constructor_parameters(cls: type) -> dict[str, inspect.Parameter]:
    parameters: dict[str, inspect.Parameter] = {}
    for klass in cls.__mro__:
        init = vars(klass).get("__init__")
        if init is None:
            continue
        forwards = False
        for parameter in inspect.signature(init).parameters.values():
            if parameter.kind is inspect.Parameter.VAR_KEYWORD:
                forwards = True
            elif parameter.kind is not inspect.Parameter.VAR_POSITIONAL:
                parameters.setdefault(parameter.name, parameter)
        if not forwards:
            break
    return parameters


def _unknown(path: str, key: Any, known: Collection[str], owner: str) -> str:
    """The message for an unknown key: the closest known keys, then all of them.

    :param owner: what the key is not an argument of (a class name, ``action_noise``).
    """
    close = difflib.get_close_matches(str(key), sorted(known), n=3, cutoff=0.6)
    hint = f"; did you mean {' or '.join(map(repr, close))}?" if close else ""
    listed = f"known: {', '.join(sorted(known))}" if known else f"{owner} takes none"
    return f"unknown hyperparameter {path!r} (not an argument of {owner}){hint} ({listed})"


def _policy_kwargs_problems(learner: Learner, policy_kwargs: Any) -> list[str]:
    """What is wrong with ``policy_kwargs``: keys the policy class does not take, their
    values, and ``features_extractor_kwargs`` keys the features extractor does not take."""
    if not isinstance(policy_kwargs, Mapping):
        return [f"hyperparameter 'policy_kwargs' must be a mapping, got {policy_kwargs!r}"]
    policy = learner.policy
    if isinstance(policy, str):
        policy = learner.algorithm.policy_aliases[policy]
    parameters = _constructor_parameters(policy)
    known = _constructor_keys(policy, "policy")
    problems = [
        _unknown(f"policy_kwargs.{key}", key, known, policy.__name__)
        for key in policy_kwargs
        if key not in known
    ]
    for key, check in _POLICY_VALUE_CHECKS.items():
        value = policy_kwargs.get(key)
        if value is not None:
            problem = check(value)
            if problem:
                problems.append(
                    f"hyperparameter 'policy_kwargs.{key}' must be {problem}, got {value!r}"
                )
    extractor = policy_kwargs.get("features_extractor_class")
    if extractor is None and "features_extractor_class" in parameters:
        extractor = parameters["features_extractor_class"].default
    extractor_kwargs = policy_kwargs.get("features_extractor_kwargs")
    if extractor_kwargs is None or not isinstance(extractor, type):
        return problems
    if not isinstance(extractor_kwargs, Mapping):
        problems.append(
            "hyperparameter 'policy_kwargs.features_extractor_kwargs' must be a mapping, "
            f"got {extractor_kwargs!r}"
        )
        return problems
    known = _constructor_keys(extractor, "extractor")
    problems += [
        _unknown(f"policy_kwargs.features_extractor_kwargs.{key}", key, known, extractor.__name__)
        for key in extractor_kwargs
        if key not in known
    ]
    return problems


def _noise_problems(noise: Any) -> list[str]:
    """What is wrong with an ``action_noise`` mapping (see ``sb3_kwargs``); an SB3
    ``ActionNoise`` object is taken as it is."""
    if noise is None or isinstance(noise, ActionNoise):
        return []
    if not isinstance(noise, Mapping) or noise.get("type") not in _NOISES:
        return [
            f"hyperparameter 'action_noise' must be a mapping with type in {sorted(_NOISES)}, "
            f"got {noise!r}"
        ]
    problems = [
        _unknown(f"action_noise.{key}", key, _NOISE_KEYS, "action_noise")
        for key in noise
        if key not in _NOISE_KEYS
    ]
    checks = {
        "sigma": _real(0.0),
        "decay_episodes": _real(0.0, low_open=True),
        "initial_scale": _real(0.0),
        "final_scale": _real(0.0),
    }
    for key, check in checks.items():
        value = noise.get(key)
        if value is not None:
            problem = check(value)
            if problem:
                problems.append(
                    f"hyperparameter 'action_noise.{key}' must be {problem}, got {value!r}"
                )
    return problems


def _real(
    low: float = -math.inf, high: float = math.inf, low_open: bool = False
) -> Callable[[Any], str | None]:
    """A check: a finite real number (not a bool) in ``[low, high]`` (``(low, high]``)."""
    bracket = "(" if low_open else "["
    what = f"a finite number in {bracket}{low}, {high}{')' if high == math.inf else ']'}"

    def check(value: Any) -> str | None:
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            return what
        too_low = value <= low if low_open else value < low
        return what if not math.isfinite(value) or too_low or value > high else None

    return check


def _integer(low: int) -> Callable[[Any], str | None]:
    """A check: an integer (not a bool) >= ``low``."""

    def check(value: Any) -> str | None:
        if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < low:
            return f"an integer >= {low}"
        return None

    return check


def _one_of(kinds: tuple[type, ...], what: str) -> Callable[[Any], str | None]:
    """A check: an instance of one of ``kinds``."""
    return lambda value: None if isinstance(value, kinds) else what


def _learning_rate(value: Any) -> str | None:
    if callable(value) or _real(0.0, low_open=True)(value) is None:
        return None
    return "a finite number > 0 or a schedule (a callable)"


def _train_freq(value: Any) -> str | None:
    what = 'an integer >= 1 or [n, "step" | "episode"] with n >= 1'
    if isinstance(value, list | tuple):
        if len(value) != 2 or value[1] not in ("step", "episode"):
            return what
        value = value[0]
    return what if _integer(1)(value) else None


def _net_arch(value: Any) -> str | None:
    what = "a list of layer sizes (integers >= 1) or a mapping of such lists (pi, qf)"
    layers = list(value.values()) if isinstance(value, Mapping) else [value]
    for sizes in layers:
        if not isinstance(sizes, list | tuple) or any(_integer(1)(size) for size in sizes):
            return what
    return None


def _activation(value: Any) -> str | None:
    if isinstance(value, str):
        return None if value in _ACTIVATIONS else f"one of {sorted(_ACTIVATIONS)}"
    if isinstance(value, type) and issubclass(value, nn.Module):
        return None
    return f"one of {sorted(_ACTIVATIONS)} or a torch module class"


def _is_class(value: Any) -> str | None:
    return None if isinstance(value, type) else "a class (not a name: YAML cannot give one)"


_VALUE_CHECKS: dict[str, Callable[[Any], str | None]] = {
    "learning_rate": _learning_rate,
    "buffer_size": _integer(1),
    "learning_starts": _integer(0),
    "batch_size": _integer(1),
    "tau": _real(0.0, 1.0),
    "gamma": _real(0.0, 1.0),
    "train_freq": _train_freq,
    "gradient_steps": _integer(-1),
    "n_steps": _integer(1),
    "policy_delay": _integer(1),
    "target_policy_noise": _real(0.0),
    "target_noise_clip": _real(0.0),
    "stats_window_size": _integer(1),
    "optimize_memory_usage": _one_of((bool,), "true or false"),
    "verbose": _integer(0),
    "seed": _integer(0),
    "updates_per_episode": _real(0.0, low_open=True),
    "replay_buffer_class": _is_class,
    "replay_buffer_kwargs": _one_of((Mapping,), "a mapping"),
}
_POLICY_VALUE_CHECKS: dict[str, Callable[[Any], str | None]] = {
    "net_arch": _net_arch,
    "activation_fn": _activation,
    "features_extractor_class": _is_class,
    "optimizer_class": _is_class,
    "optimizer_kwargs": _one_of((Mapping,), "a mapping"),
    "n_critics": _integer(1),
    "share_features_extractor": _one_of((bool,), "true or false"),
    "normalize_images": _one_of((bool,), "true or false"),
}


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
    # Applied to the built model by make_model, not a constructor argument.
    kwargs.pop("imitation", None)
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


def make_model(
    name: str,
    env: VecEnv | None = None,
    config: UAVAoIConfig | None = None,
    n_envs: int | None = None,
    seed: int | None = 0,
    hyperparams: dict[str, Any] | None = None,
    progress_bar: bool = False,
    **overrides: Any,
) -> BaseAlgorithm:
    """A fresh stock SB3 model of learner ``name`` with the project's defaults.

    What ``sb3-uav train --algo NAME`` builds: the learner's algorithm and policy
    (``LEARNERS[name]``) with ``default_hyperparams(name)`` (sb3_uav/hyperparams/defaults.yaml)
    changed by ``hyperparams`` and then ``overrides`` (``merge_hyperparams``), turned into SB3
    kwargs by ``sb3_kwargs`` for this env's action shape, env copies and episode length. So
    ``make_model("cadtc", n_envs=32)`` is the same learner as ``--algo cadtc --n-envs 32``::

        model = make_model("cadtc", n_envs=32, seed=0)
        model.learn(200_000)

    :param name: learner name (``sb3_uav.learners.LEARNERS``: cadtc, cadtc-nosc, ddpg, td3,
        maddpg, matd3).
    :param env: the training VecEnv; ``None`` builds the learner's view (``learner.view``:
        local, joint or centralized :class:`sb3_uav.vec_env.UAVVecEnv`) of ``config`` with
        ``n_envs`` copies, seeded with ``seed``.
    :param config: the scenario; ``None``: ``env.config`` when ``env`` has one, else the
        defaults.
    :param n_envs: env copies (``None``: ``env.num_copies`` when ``env`` has it, else 1).
    :param seed: seed of the model (and of the env built here).
    :param hyperparams: changes to the defaults as YAML data (what ``--hyperparams FILE``
        holds), e.g. ``{"batch_size": 256}``. An ``imitation`` section
        (``sb3_uav.imitation.ImitationSpec``, e.g. ``{"imitation": {"teacher":
        "auction-joint"}}``) warm-starts the actor by behaviour cloning before it is returned.
    :param progress_bar: show progress bars of the imitation warm start, if any.
    :param overrides: more changes, applied last: hyperparameters (``learning_starts=100``,
        ``updates_per_episode=2``) and SB3 constructor arguments (``tensorboard_log=``,
        ``device=``, ``verbose=``).
    """
    learner = get_learner(name)
    if env is not None:
        env_config = getattr(env, "config", None)
        if config is None:
            config = env_config
        elif env_config is not None and env_config != config:
            raise ValueError("config differs from env.config: give one of them")
        view = getattr(env, "view", None)
        if isinstance(view, SlotView) and type(view) is not learner.view:
            wanted = learner.view.name
            raise ValueError(
                f"{name} reads the {wanted!r} observation view but env gives {view.name!r}: "
                f"leave env out, or build it with the {wanted!r} view"
            )
        copies = getattr(env, "num_copies", None)
        if n_envs is None:
            n_envs = copies if copies is not None else 1
        elif copies is not None and copies != n_envs:
            raise ValueError(f"n_envs={n_envs} but env has {copies} env copies")
    config = config if config is not None else UAVAoIConfig()
    n_envs = 1 if n_envs is None else n_envs
    n_envs = check_positive_int(n_envs, "n_envs")
    if env is None:
        # Imported here: sb3_uav.training builds on this module.

        env = make_vec_env(learner, config, n_envs=n_envs, seed=seed)
    resolved = merge_hyperparams(default_hyperparams(name), hyperparams or {})
    resolved = merge_hyperparams(resolved, overrides)
    validate_hyperparams(name, resolved, reserved=("env", "policy", "seed"))
    kwargs = sb3_kwargs(
        resolved,
        action_shape=env.action_space.shape,
        env_copies=n_envs,
        episode_length=config.episode_length,
    )
    model = learner.algorithm(learner.policy, env, seed=seed, **kwargs)
    if resolved.get("imitation") is not None:
        from sb3_uav.imitation import ImitationSpec, keep_teacher_in_objective, pretrain_actor

        spec = ImitationSpec.from_mapping(resolved["imitation"])
        keep_teacher_in_objective(model, config, spec)
        model.imitation_result = pretrain_actor(
            model, config, spec, seed=0 if seed is None else seed, progress_bar=progress_bar
        )
    return model
