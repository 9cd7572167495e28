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
import numbers
from typing import Any

from stable_baselines3 import TD3
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.vec_env import VecEnv

from sb3_uav.cadtc import FEATURES_EXTRACTORS, SetFeaturesExtractor
from sb3_uav.envs.config import UAVAoIConfig
from sb3_uav.envs.observation import global_state_size
from sb3_uav.envs.validation import check_positive_int
from sb3_uav.learners.fast_updates import FastUpdates, fast_algorithm
from sb3_uav.learners.hyperparam_checks import ACTIVATIONS, validate_hyperparams
from sb3_uav.learners.registry import (
    Learner,
    default_hyperparams,
    get_learner,
    merge_hyperparams,
    reads_state,
    slots_per_env,
)
from sb3_uav.noise import ActionNoiseSpec
from sb3_uav.vec_env import JointView, SlotView, make_vec_env

# Keys of the hyperparameter data that are this project's, not an SB3 constructor's:
# ``sb3_kwargs`` turns them into SB3 arguments.
# Constructor arguments the caller supplies itself, never hyperparameter data.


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
    - ``reset_every_episodes: E`` is applied by ``make_model`` (periodic network resets,
      ``sb3_uav.learners.fast_updates.FastUpdates.reset_every_timesteps``), not passed on.
    - ``policy_kwargs.activation_fn: relu|tanh|elu|leaky_relu`` becomes a torch module class,
      ``policy_kwargs.features_extractor_class: sets`` the Deep Sets extractor
      (``sb3_uav.cadtc.FEATURES_EXTRACTORS``).

    Everything else passes through unchanged.

    :param hyperparams: the resolved hyperparameters (YAML data).
    :param action_shape: shape of one VecEnv slot's action: ``(2,)`` per UAV, ``(N, 2)`` for
        the centralized view.
    :param env_copies: scenario copies stepped in parallel (the ``n_envs`` of training).
    :param episode_length: slots per episode (``config.episode_length``).
    """
    kwargs = copy.deepcopy(hyperparams)
    # Applied by make_model, not constructor arguments.
    kwargs.pop("imitation", None)
    kwargs.pop("minibatches", None)
    kwargs.pop("reset_every_episodes", None)
    noise = kwargs.pop("action_noise", None)
    if isinstance(noise, ActionNoise):
        kwargs["action_noise"] = noise  # an SB3 noise given from Python, taken as it is
    elif noise is not None:
        spec = noise if isinstance(noise, ActionNoiseSpec) else ActionNoiseSpec.from_mapping(noise)
        kwargs["action_noise"] = spec.build(action_shape, env_copies, episode_length)
    updates = kwargs.pop("updates_per_episode", None)
    if updates is not None:
        clash = sorted({"train_freq", "gradient_steps"} & set(kwargs))
        if clash:
            raise ValueError(f"updates_per_episode replaces {clash}: give one or the other")
        if isinstance(updates, bool) or not isinstance(updates, numbers.Real) or updates <= 0:
            raise ValueError(f"updates_per_episode must be a number > 0, got {updates!r}")
        kwargs["train_freq"] = (int(episode_length), "step")
        kwargs["gradient_steps"] = max(1, round(float(updates) * env_copies))
    policy_kwargs = kwargs.get("policy_kwargs") or {}
    _resolve_name(policy_kwargs, "activation_fn", ACTIVATIONS, "one of")
    _resolve_name(
        policy_kwargs, "features_extractor_class", FEATURES_EXTRACTORS, "a class or one of"
    )
    if policy_kwargs:
        kwargs["policy_kwargs"] = policy_kwargs
    return kwargs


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

    :param name: learner name (``sb3_uav.learners.registry.LEARNERS``: cadtc, cadtc-nosc, ddpg, td3,
        maddpg, matd3, ippo, mappo).
    :param env: the training VecEnv; ``None`` builds the learner's view (``learner.view``:
        local, joint or centralized :class:`sb3_uav.vec_env.UAVVecEnv`) of ``config`` with
        ``n_envs`` copies, seeded with ``seed``.
    :param config: the scenario; ``None``: ``env.config`` when ``env`` has one, else the
        defaults.
    :param n_envs: env copies (``None``: ``env.num_copies`` when ``env`` has it, else 1).
    :param seed: seed of the model (and of the env built here).
    :param hyperparams: changes to the defaults as YAML data (what ``--hyperparams FILE``
        holds), e.g. ``{"batch_size": 256}``. An ``imitation`` section
        (a mapping of ``sb3_uav.imitation.ImitationSpec`` fields, or the spec itself, e.g.
        ``{"imitation": {"teacher": "auction-joint"}}``) warm-starts the actor by behaviour
        cloning before it is returned. ``reset_every_episodes: E`` (the DDPG/TD3 learners)
        re-initialises the actor, the critics, their targets and optimizers every E joint
        episodes of training, keeping the replay buffer (``FastUpdates.reset_networks``).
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
    resolved = merge_hyperparams(default_hyperparams(name), hyperparams or {})
    resolved = merge_hyperparams(resolved, overrides)
    validate_hyperparams(name, resolved, reserved=("env", "policy", "seed"))
    with_state = reads_state(resolved)
    if env is None:
        env = make_vec_env(learner, config, n_envs=n_envs, seed=seed, with_state=with_state)
    elif with_state != getattr(getattr(env, "view", None), "with_state", False):
        raise ValueError(
            "policy_kwargs.critic_observation is "
            + (
                "'state', but env's observations do not end with the global state: "
                if with_state
                else "not 'state', but env's observations end with the global state: "
            )
            + "leave env out, or build it with make_vec_env(..., with_state=...)"
        )
    return build_checked_model(learner, env, config, n_envs, seed, resolved, progress_bar)


def build_checked_model(
    learner: Learner,
    env: VecEnv,
    config: UAVAoIConfig,
    n_envs: int,
    seed: int | None,
    hyperparams: dict[str, Any],
    progress_bar: bool = False,
) -> BaseAlgorithm:
    """The model :func:`make_model` builds, from inputs checked already: ``hyperparams``
    resolved and validated for ``learner`` (a :class:`~sb3_uav.training.run.TrainingRun`'s
    ``model_hyperparams``, which its construction checked, or :func:`make_model`'s own) and
    ``env`` its view of ``config`` with ``n_envs`` copies. Nothing is checked again: the
    training path builds its model here.

    :param learner: the learner.
    :param env: its training VecEnv.
    :param config: the scenario.
    :param n_envs: env copies of ``env``.
    :param seed: seed of the model.
    :param hyperparams: the resolved hyperparameters; the ``action_noise`` and ``imitation``
        sections as mappings or as their parsed specs; SB3 constructor arguments
        (``tensorboard_log``, ``device``, ``verbose``) among them.
    :param progress_bar: show progress bars of the imitation warm start, if any.
    """
    resolved = hyperparams
    action_shape = env.action_space.shape
    # Every learner's algorithm acts in a Box, which has a shape.
    assert action_shape is not None
    kwargs = sb3_kwargs(
        resolved,
        action_shape=action_shape,
        env_copies=n_envs,
        episode_length=config.episode_length,
    )
    kwargs["policy_kwargs"] = scenario_policy_kwargs(learner, kwargs.get("policy_kwargs"), config)
    if resolved.get("minibatches") is not None:
        # PPO's batch: the rollout (n_steps per slot, every slot) split into minibatches.
        rollout = int(kwargs.get("n_steps", 2048)) * env.num_envs
        kwargs["batch_size"] = max(2, rollout // int(resolved["minibatches"]))
    # SB3's DDPG and TD3 with a leaner train(): the same run in fewer CPU-seconds.
    algorithm = fast_algorithm(learner.algorithm)
    model = algorithm(learner.policy, env, seed=seed, **kwargs)
    if resolved.get("reset_every_episodes") is not None:
        assert isinstance(model, FastUpdates)  # validate_hyperparams refused the others
        # A joint episode is episode_length steps of every slot of one env copy.
        episode = config.episode_length * slots_per_env(learner, config)
        model.reset_every_timesteps = int(resolved["reset_every_episodes"]) * episode
    if resolved.get("imitation") is not None:
        from sb3_uav.imitation import (
            ImitationSpec,
            frozen_copy,
            keep_teacher_in_objective,
            pretrain_actor,
        )

        given = resolved["imitation"]
        # A TrainingRun hands over the spec it parsed; Python keywords and YAML give a mapping.
        spec = given if isinstance(given, ImitationSpec) else ImitationSpec.from_mapping(given)
        assert isinstance(model, TD3)  # every learner's algorithm: DDPG, MADDPG are TD3s
        if not spec.keeps_clone:
            # Before the warm start: a teacher that cannot be kept in the objective costs nothing.
            keep_teacher_in_objective(model, config, spec)
        result = pretrain_actor(
            model, config, spec, seed=0 if seed is None else seed, progress_bar=progress_bar
        )
        if spec.keeps_clone:
            keep_teacher_in_objective(model, config, spec, frozen_copy(model.policy.actor))
        # An attribute of ours that SB3's class does not declare (saved with the model).
        setattr(model, "imitation_result", result)  # noqa: B010
    return model


def _resolve_name(
    policy_kwargs: dict[str, Any], key: str, classes: dict[str, type], what: str
) -> None:
    """Replace a YAML name under ``policy_kwargs[key]`` by its class in ``classes``."""
    name = policy_kwargs.get(key)
    if isinstance(name, str):
        if name not in classes:
            raise ValueError(f"policy_kwargs.{key} must be {what} {sorted(classes)}, got {name!r}")
        policy_kwargs[key] = classes[name]


def _follow_scenario(policy_kwargs: dict[str, Any], key: str, value: int, what: str) -> None:
    """Set ``features_extractor_kwargs[key]`` to the scenario's ``value``; ValueError when it
    is given and differs (``what`` names the scenario's count)."""
    extractor = policy_kwargs.setdefault("features_extractor_kwargs", {})
    given = extractor.setdefault(key, value)
    if given != value:
        raise ValueError(
            f"policy_kwargs.features_extractor_kwargs.{key} = {given!r} but the scenario "
            f"observes {value} {what}: leave it out, it follows the scenario"
        )


def scenario_policy_kwargs(
    learner: Learner, policy_kwargs: dict[str, Any] | None, config: UAVAoIConfig
) -> dict[str, Any]:
    """``policy_kwargs`` with what follows from the scenario, as :func:`make_model` builds
    the policy (and a model file's loader rebuilds it): a joint-view learner's neighbour count
    (:func:`joint_policy_kwargs`) and, for a critic that sees the state, its length
    ``state_size``.

    :param learner: the learner.
    :param policy_kwargs: the policy kwargs from the hyperparameters (not changed).
    :param config: the scenario the model trains on.
    """
    resolved = copy.deepcopy(policy_kwargs) if policy_kwargs else {}
    if learner.view is JointView:
        resolved = joint_policy_kwargs(resolved, config)
    extractor = resolved.get("features_extractor_class")
    extractor_kwargs = resolved.get("features_extractor_kwargs") or {}
    if extractor in ("sets", SetFeaturesExtractor) or (
        learner.view is JointView and extractor_kwargs.get("observation_encoder") == "sets"
    ):
        # The Deep Sets encoder splits each observation into its SN and UAV blocks by it.
        _follow_scenario(resolved, "observed_sensors", config.observed_sensors, "SNs")
    if reads_state({"policy_kwargs": resolved}):
        resolved["state_size"] = global_state_size(config)
    return resolved


def joint_policy_kwargs(
    policy_kwargs: dict[str, Any] | None, config: UAVAoIConfig
) -> dict[str, Any]:
    """``policy_kwargs`` of a learner reading the joint view, with the scenario's neighbour
    count (``observed_uavs``) as its features extractor's ``num_neighbours``: the extractor
    splits each joint observation into the own and the neighbours' parts by it.

    :param policy_kwargs: the policy kwargs from the hyperparameters (not changed).
    :param config: the scenario the model trains on.
    :raises ValueError: ``features_extractor_kwargs.num_neighbours`` given and not the
        scenario's ``observed_uavs``.
    """
    resolved = copy.deepcopy(policy_kwargs) if policy_kwargs else {}
    _follow_scenario(resolved, "num_neighbours", config.observed_uavs, "neighbours (observed_uavs)")
    return resolved
