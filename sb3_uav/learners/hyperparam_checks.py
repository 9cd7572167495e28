"""Hyperparameter data checked before a model is built: unknown keys (with "did you mean"),
values SB3 would reject late or obscurely, and the project's own sections (action noise,
``updates_per_episode``, ``imitation``).
"""

from __future__ import annotations

import difflib
import importlib
import inspect
import math
import numbers
from collections.abc import Callable, Collection, Mapping
from typing import Any

from stable_baselines3 import TD3
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
from torch import nn

from sb3_uav.envs.config import UAVAoIConfig
from sb3_uav.learners.fast_updates import FastUpdates, fast_algorithm
from sb3_uav.learners.registry import LEARNERS, Learner, get_learner
from sb3_uav.noise import NOISE_KEYS, NOISES, ActionNoiseSpec
from sb3_uav.vec_env import CentralizedView

PROJECT_KEYS = ("action_noise", "updates_per_episode", "imitation", "reset_every_episodes")
"""The off-policy learners' own keys (sb3_uav.learners.factory.sb3_kwargs turns them into SB3's;
make_model applies ``reset_every_episodes``, for the learners :func:`_reset_problems` allows)."""

ON_POLICY_PROJECT_KEYS = ("minibatches",)
"""The on-policy (PPO) learners' own keys: ``minibatches``, the mini-batches per rollout
(``batch_size`` = the rollout's transitions / minibatches,
``sb3_uav.learners.factory.make_model``)."""


def project_keys(learner: Learner) -> tuple[str, ...]:
    """The keys of :data:`PROJECT_KEYS` or :data:`ON_POLICY_PROJECT_KEYS` ``learner`` takes."""
    if issubclass(learner.algorithm, OnPolicyAlgorithm):
        return ON_POLICY_PROJECT_KEYS
    return PROJECT_KEYS


MAX_BATCH_SIZE = 2**20
"""The largest ``batch_size`` taken (1,048,576 transitions, 1,024 times the defaults'): a cap
well above any that trains, and below those that fail only at the first update, when a
minibatch of that many observations and network activations does not fit in memory."""

MAX_BUFFER_SIZE = 10**8
"""The largest ``buffer_size`` taken (100 million transitions, 1,000 times the defaults'): SB3
allocates the replay buffer's observations at once, a few hundred bytes each."""

MAX_N_STEPS = 2**20
"""The largest ``n_steps`` taken: PPO's rollout per VecEnv slot (its buffer holds n_steps x
slots observations) or the off-policy learners' n-step returns."""

MAX_WIDTH = 2**14
"""The widest hidden layer taken (16,384 units, 64 times the widest tuned one) in
``policy_kwargs.net_arch`` and the features extractor's widths: one such layer after another
is 268 million weights, a gigabyte with Adam's moments, and a wider one does not fit."""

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
      (``inspect.signature``, following ``**kwargs`` to the base classes) or one of the
      learner's own keys (:func:`project_keys`);
    - ``policy_kwargs`` keys are arguments of the policy class (an SB3 alias such as
      ``"MlpPolicy"`` resolved through ``policy_aliases``), ``features_extractor_kwargs`` keys
      arguments of the features extractor (``policy_kwargs.features_extractor_class`` or the
      policy's default);
    - values SB3 would reject late or obscurely: ``learning_rate`` a number > 0 or a schedule
      (callable), ``batch_size``/``buffer_size``/``n_steps`` integers from 1 up to a cap far
      above what fits in memory (:data:`MAX_BATCH_SIZE`, ...), ``gamma``/``tau`` in [0, 1],
      ``train_freq`` ``n`` or ``[n, "step"|"episode"]``, ``action_noise``'s fields, layer
      widths (``net_arch``, the extractor's ``encoder_arch``, ``gru_hidden_size``, ...) up to
      :data:`MAX_WIDTH`, ...; ``updates_per_episode`` together with
      ``train_freq``/``gradient_steps``;
    - ``imitation``: its fields, and a teacher the TD objective's cloning term can ask on a
      minibatch (``sb3_uav.imitation.objective_teacher``).

    :param algo_name: the learner (``LEARNERS``: cadtc, ddpg, ...).
    :param hyperparams: the data (the defaults merged with a ``--hyperparams`` file). A
        ``None`` (YAML ``null``) is taken where it is the constructor's default (SB3 takes
        None there: ``action_noise``, ``target_kl``, ...) and for the project's own keys, where
        it unsets one (``updates_per_episode: null``); anywhere else it is refused, as SB3
        would fail on it at the first update (``target_policy_noise``) or read it as false
        (``normalize_advantage``).
    :param reserved: keys the caller passes to the constructor itself (``seed``,
        ``device``, ... in ``sb3_uav.training.trainer.build_model``): giving them here is an error.
    :raises ValueError: naming each faulty key as a dotted path (``policy_kwargs.net_arch``)
        and, for an unknown key, the closest known ones.
    """
    learner = get_learner(algo_name)
    if not isinstance(hyperparams, Mapping):
        raise ValueError(
            f"hyperparameters of {algo_name} must be a mapping, got {type(hyperparams).__name__}"
        )
    problems: list[str] = []
    known = _constructor_keys(learner.algorithm, "algorithm") | set(project_keys(learner))
    known.add("reset_every_episodes")  # refused by _reset_problems where it does not apply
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
    # With minibatches, make_model sets SB3's batch_size: a null one is unset, not passed.
    replaced = ("batch_size",) if hyperparams.get("minibatches") is not None else ()
    problems += _null_problems(hyperparams, learner.algorithm, "algorithm", (*reserved, *replaced))
    problems += _value_problems(hyperparams, _VALUE_CHECKS)
    if hyperparams.get("updates_per_episode") is not None:
        clash = sorted({"train_freq", "gradient_steps"} & set(hyperparams))
        if clash:
            problems.append(f"updates_per_episode replaces {clash}: give one or the other")
    problems += _noise_problems(hyperparams.get("action_noise"))
    problems += _imitation_problems(learner, hyperparams.get("imitation"))
    problems += _reset_problems(learner, hyperparams)
    policy_kwargs = hyperparams.get("policy_kwargs")
    if policy_kwargs is not None:
        problems += _policy_kwargs_problems(learner, policy_kwargs)
    problems += _combination_problems(hyperparams)
    if problems:
        raise ValueError(f"hyperparameters of {algo_name}: " + "; ".join(problems))


def _combination_problems(hyperparams: Mapping[str, Any]) -> list[str]:
    """Settings that are each fine and do not work together."""
    problems = []
    if hyperparams.get("minibatches") is not None and hyperparams.get("batch_size") is not None:
        # make_model sets SB3's batch_size from minibatches: the record would say another.
        problems.append(
            "hyperparameters 'batch_size' and 'minibatches' are both set, and minibatches sets "
            "SB3's batch_size (the rollout / minibatches): give one (minibatches: null to use "
            "batch_size)"
        )
    return problems


def _reset_problems(learner: Learner, hyperparams: Mapping[str, Any]) -> list[str]:
    """What is wrong with ``reset_every_episodes``: the learners whose training
    (``sb3_uav.learners.fast_updates.FastUpdates``) resets the networks take it, without a
    warm start, which the first reset would discard."""
    if hyperparams.get("reset_every_episodes") is None:
        return []
    resetting = sorted(name for name, entry in LEARNERS.items() if _resets(entry))
    if not _resets(learner):
        return [
            "hyperparameter 'reset_every_episodes' (periodic network resets) is for the "
            f"DDPG/TD3 learners {', '.join(resetting)}, not {learner.name}: remove it"
        ]
    if hyperparams.get("imitation") is not None:
        return [
            "hyperparameter 'reset_every_episodes' re-initialises the actor, which discards "
            "the imitation warm start: give one or the other"
        ]
    return []


def _resets(learner: Learner) -> bool:
    """Whether ``learner`` trains with ``FastUpdates``, which does the periodic resets."""
    return issubclass(fast_algorithm(learner.algorithm), FastUpdates)


def _imitation_problems(learner: Learner, imitation: Any) -> list[str]:
    """What is wrong with an ``imitation`` mapping or spec (``sb3_uav.imitation.ImitationSpec``)
    for ``learner``: its fields, the learner, and a teacher the TD objective cannot ask on
    the student's minibatches (``objective_teacher``, checked on the default scenario: which
    view a teacher and a learner read does not depend on it)."""
    if imitation is None or "imitation" not in project_keys(learner):
        return []  # an on-policy learner's is an unknown key, said as such
    if learner.view is CentralizedView:
        return [f"imitation warm-starts the per-agent learners only, not {learner.name}"]
    if not issubclass(learner.algorithm, TD3):
        # The warm start and the cloning term work on a TD3/DDPG actor and critic.
        cloning = sorted(
            name
            for name, entry in LEARNERS.items()
            if issubclass(entry.algorithm, TD3) and entry.view is not CentralizedView
        )
        return [
            f"imitation warm-starts the DDPG/TD3 learners {', '.join(cloning)}, not "
            f"{learner.name}: remove it"
        ]
    # Imported here: the spec lives with the code that runs it, which needs torch.
    from sb3_uav.imitation import ImitationSpec, objective_teacher

    try:
        spec = (
            imitation
            if isinstance(imitation, ImitationSpec)
            else ImitationSpec.from_mapping(imitation)
        )
        objective_teacher(spec, learner.view.name, UAVAoIConfig())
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
    # critic_observation and state_size say their own (a null critic_observation included).
    skip = ("critic_observation", "state_size")
    problems += _null_problems(policy_kwargs, policy, "policy", skip, "policy_kwargs.")
    problems += _value_problems(policy_kwargs, _POLICY_VALUE_CHECKS, "policy_kwargs.")
    if "state_size" in policy_kwargs and "state_size" in known:
        problems.append(
            "hyperparameter 'policy_kwargs.state_size' is set by sb3-uav from the scenario "
            "(the global state's length): remove it"
        )
    choices = getattr(importlib.import_module(policy.__module__), "CRITIC_OBSERVATIONS", None)
    critic_observation = policy_kwargs.get("critic_observation")
    if "critic_observation" in policy_kwargs and choices is not None:
        if not isinstance(critic_observation, str) or critic_observation not in choices:
            problems.append(
                f"hyperparameter 'policy_kwargs.critic_observation' must be one of "
                f"{list(choices)}, got {critic_observation!r}"
            )
    extractor = policy_kwargs.get("features_extractor_class")
    if extractor is None and "features_extractor_class" in parameters:
        extractor = parameters["features_extractor_class"].default
    elif isinstance(extractor, str):
        from sb3_uav.cadtc.set_encoder import FEATURES_EXTRACTORS

        # A name of a hyperparameter file (sets): sb3_kwargs builds its class.
        extractor = FEATURES_EXTRACTORS.get(extractor)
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
    prefix = "policy_kwargs.features_extractor_kwargs."
    problems += [
        _unknown(f"{prefix}{key}", key, known, extractor.__name__)
        for key in extractor_kwargs
        if key not in known
    ]
    problems += _null_problems(extractor_kwargs, extractor, "extractor", prefix=prefix)
    # By name: the extractors' keys of one name mean one thing (CADTCExtractor's,
    # SetFeaturesExtractor's); an unknown one is said above.
    checks = {key: check for key, check in _EXTRACTOR_VALUE_CHECKS.items() if key in known}
    problems += _value_problems(extractor_kwargs, checks, prefix)
    return problems


def _null_problems(
    values: Mapping[str, Any],
    cls: type,
    role: str,
    skip: Collection[str] = (),
    prefix: str = "",
) -> list[str]:
    """The keys of ``values`` that are None (YAML null) where ``cls``'s constructor does not
    default to None: SB3 would fail on such a value at the first update or read it as false.

    :param values: a hyperparameter mapping (the top level, ``policy_kwargs``, ...).
    :param cls: the class ``values`` go to (the algorithm, the policy, the extractor).
    :param role: ``cls``'s entry of ``_POSITIONAL`` (its arguments the caller supplies).
    :param skip: keys whose None another check reports (or that may be None there).
    :param prefix: the dotted path of ``values`` in the hyperparameters.
    """
    parameters = _constructor_parameters(cls)
    problems = []
    for key, value in values.items():
        parameter = parameters.get(key)
        if value is not None or parameter is None or key in skip or key.startswith("_"):
            continue
        default = parameter.default
        if default is None:
            continue
        if default is inspect.Parameter.empty:
            wanted = "give a value"
        else:
            shown = default.__name__ if isinstance(default, type) else repr(default)
            wanted = f"give a value ({cls.__name__}'s default: {shown})"
        problems.append(
            f"hyperparameter {prefix + key!r} is null, which {cls.__name__} does not take "
            f"(null stands for the default only where that default is null): {wanted}"
        )
    return problems


def _noise_problems(noise: Any) -> list[str]:
    """What is wrong with an ``action_noise`` mapping (:class:`sb3_uav.noise.ActionNoiseSpec`
    checks its values); an SB3 ``ActionNoise`` object or a spec is taken as it is."""
    if noise is None or isinstance(noise, ActionNoise | ActionNoiseSpec):
        return []
    if not isinstance(noise, Mapping) or noise.get("type") not in NOISES:
        return [
            f"hyperparameter 'action_noise' must be a mapping with type in {sorted(NOISES)}, "
            f"got {noise!r}"
        ]
    unknown = [
        _unknown(f"action_noise.{key}", key, NOISE_KEYS, "action_noise")
        for key in noise
        if key not in NOISE_KEYS
    ]
    if unknown:
        return unknown
    try:
        ActionNoiseSpec.from_mapping(dict(noise))
    except ValueError as error:
        return [str(error)]
    return []


def _value_problems(
    values: Mapping[str, Any],
    checks: Mapping[str, Callable[[Any], str | None]],
    prefix: str = "",
) -> list[str]:
    """What ``checks`` find wrong with the values of ``values`` (``None`` values pass).

    :param values: a hyperparameter mapping (the top level, ``policy_kwargs``, ...).
    :param checks: key -> a check returning what the value must be, or None when it is fine.
    :param prefix: the dotted path of ``values`` in the hyperparameters (``"policy_kwargs."``).
    """
    problems = []
    for key, check in checks.items():
        value = values.get(key)
        problem = None if value is None else check(value)
        if problem:
            problems.append(f"hyperparameter {prefix + key!r} must be {problem}, got {value!r}")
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
        # `not value <= high`: numbers.Real declares <= but not > (value is finite here).
        return what if not math.isfinite(value) or too_low or not value <= high else None

    return check


def _integer(low: int, high: int | None = None) -> Callable[[Any], str | None]:
    """A check: an integer (not a bool) >= ``low`` (and <= ``high``)."""
    what = f"an integer >= {low}" if high is None else f"an integer in [{low}, {high:,}]"

    def check(value: Any) -> str | None:
        if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < low:
            return what
        return what if high is not None and int(value) > high else None

    return check


def _layer_sizes(non_empty: bool = False) -> Callable[[Any], str | None]:
    """A check: a list of layer widths, integers in [1, :data:`MAX_WIDTH`] (at least one with
    ``non_empty``)."""
    width = _integer(1, MAX_WIDTH)
    sizes = f"list of layer sizes (integers in [1, {MAX_WIDTH:,}])"
    what = f"a non-empty {sizes}" if non_empty else f"a {sizes}"

    def check(value: Any) -> str | None:
        if not isinstance(value, list | tuple) or (non_empty and not value):
            return what
        return what if any(width(size) for size in value) else None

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


def _clip_range(value: Any) -> str | None:
    if callable(value) or _real(0.0, low_open=True)(value) is None:
        return None
    return "a finite number > 0 or a schedule (a callable)"


def _net_arch(value: Any) -> str | None:
    what = (
        f"a list of layer sizes (integers in [1, {MAX_WIDTH:,}]) or a mapping of such lists "
        "(pi, qf)"
    )
    layers = list(value.values()) if isinstance(value, Mapping) else [value]
    return what if any(_layer_sizes()(sizes) for sizes in layers) else None


def _activation(value: Any) -> str | None:
    if isinstance(value, str):
        return None if value in ACTIVATIONS else f"one of {sorted(ACTIVATIONS)}"
    if isinstance(value, type) and issubclass(value, nn.Module):
        return None
    return f"one of {sorted(ACTIVATIONS)} or a torch module class"


def _is_class(value: Any) -> str | None:
    return None if isinstance(value, type) else "a class (not a name: YAML cannot give one)"


def _extractor(value: Any) -> str | None:
    from sb3_uav.cadtc.set_encoder import FEATURES_EXTRACTORS

    if isinstance(value, type) or value in FEATURES_EXTRACTORS:
        return None
    return f"a class or one of {sorted(FEATURES_EXTRACTORS)}"


_VALUE_CHECKS: dict[str, Callable[[Any], str | None]] = {
    "learning_rate": _learning_rate,
    "buffer_size": _integer(1, MAX_BUFFER_SIZE),
    "learning_starts": _integer(0),
    "batch_size": _integer(1, MAX_BATCH_SIZE),
    "tau": _real(0.0, 1.0),
    "gamma": _real(0.0, 1.0),
    "train_freq": _train_freq,
    "gradient_steps": _integer(-1),
    "n_steps": _integer(1, MAX_N_STEPS),
    "policy_delay": _integer(1),
    "target_policy_noise": _real(0.0),
    "target_noise_clip": _real(0.0),
    "stats_window_size": _integer(1),
    "optimize_memory_usage": _one_of((bool,), "true or false"),
    "verbose": _integer(0),
    "seed": _integer(0),
    "updates_per_episode": _real(0.0, low_open=True),
    "reset_every_episodes": _integer(1),
    "replay_buffer_class": _is_class,
    "replay_buffer_kwargs": _one_of((Mapping,), "a mapping"),
    "n_epochs": _integer(1),
    "gae_lambda": _real(0.0, 1.0),
    "ent_coef": _real(0.0),
    "vf_coef": _real(0.0),
    "max_grad_norm": _real(0.0, low_open=True),
    "minibatches": _integer(1),
    "clip_range": _clip_range,
    "clip_range_vf": _clip_range,
    "target_kl": _real(0.0, low_open=True),
    "normalize_advantage": _one_of((bool,), "true or false"),
    "use_sde": _one_of((bool,), "true or false"),
    "sde_sample_freq": _integer(-1),
}


_POLICY_VALUE_CHECKS: dict[str, Callable[[Any], str | None]] = {
    "net_arch": _net_arch,
    "activation_fn": _activation,
    "features_extractor_class": _extractor,
    "optimizer_class": _is_class,
    "optimizer_kwargs": _one_of((Mapping,), "a mapping"),
    "n_critics": _integer(1),
    "critic_layer_norm": _one_of((bool,), "true or false"),
    "share_features_extractor": _one_of((bool,), "true or false"),
    "normalize_images": _one_of((bool,), "true or false"),
    "ortho_init": _one_of((bool,), "true or false"),
    "log_std_init": _real(),
    "squash_output": _one_of((bool,), "true or false"),
}


_EXTRACTOR_VALUE_CHECKS: dict[str, Callable[[Any], str | None]] = {
    # sb3_uav.cadtc.policies.CADTCExtractor
    "encoder_arch": _layer_sizes(non_empty=True),
    "gru_hidden_size": _integer(1, MAX_WIDTH),
    "skip_connection": _one_of((bool,), "true or false"),
    "observation_encoder": lambda value: (
        None if value in ("mlp", "sets") else "one of ['mlp', 'sets']"
    ),
    # sb3_uav.cadtc.set_encoder.SetFeaturesExtractor
    "element_arch": _layer_sizes(),
    "output_arch": _layer_sizes(),
}
"""Checks of ``policy_kwargs.features_extractor_kwargs`` by key, for the extractors that take
it: the constructors check these too, but only once a model is built, which a tune space's
check (``sb3_uav.tuning.study.check_space``) never does."""


ACTIVATIONS = {"relu": nn.ReLU, "tanh": nn.Tanh, "elu": nn.ELU, "leaky_relu": nn.LeakyReLU}
