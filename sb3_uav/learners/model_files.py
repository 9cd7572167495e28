"""Reading trained models as data: the learner a zip holds, its run record (``NAME.yaml``)
and the model with its learner and scenario, rebuilt without unpickling the zip.
"""

from __future__ import annotations

import inspect
import json
import logging
import numbers
import re
import zipfile
from pathlib import Path
from typing import Any, TypeGuard

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.noise import VectorizedActionNoise
from stable_baselines3.common.utils import FloatSchedule

from sb3_uav.envs.config import UAVAoIConfig
from sb3_uav.envs.uav_aoi.message_channel import MessageChannel
from sb3_uav.envs.validation import check_positive_int
from sb3_uav.files import chosen_run_name, read_yaml_mapping
from sb3_uav.learners.factory import sb3_kwargs, scenario_policy_kwargs
from sb3_uav.learners.fast_updates import fast_algorithm
from sb3_uav.learners.hyperparam_checks import validate_hyperparams
from sb3_uav.learners.model_zip import check_zip_entries, data_number, detail, first_line
from sb3_uav.learners.registry import LEARNERS, Learner, get_learner, reads_state
from sb3_uav.noise import ScheduledActionNoise
from sb3_uav.vec_env import learner_action_space, make_view

logger = logging.getLogger(__name__)

SERIALIZED = ":serialized:"
"""The key of a value SB3 pickled into a zip's ``data`` JSON."""

TRUST_MODEL_NOTE = (
    "--trust-model (trust_model=True) would load it the Stable-Baselines3 way, which runs "
    "code from the file"
)

# The repr of a function SB3 writes for a method in a class's __dict__.
_METHOD_REPR = re.compile(r"<function ([\w.]+)\.\w+ at 0x[0-9a-fA-F]+>")


class UntrustedModelError(ValueError):
    """A model zip holds a pickled object that sb3-uav does not rebuild from data: loading it
    would run code from the file (``--trust-model`` does)."""


def trained_message_channel(model_path: str | Path) -> MessageChannel | None:
    """The message channel a model was trained with, from its ``NAME.yaml``; None when every
    message arrived (nothing recorded) or there is no YAML (a model saved from Python).

    :param model_path: the model file.
    """
    try:
        values = load_run_config(model_path)
    except ValueError:
        return None
    recorded = values.get("message_channel")
    return None if recorded is None else MessageChannel.from_dict(recorded)


def run_config_path(model_path: str | Path) -> Path:
    """Where the run configuration of a model file is: ``NAME.yaml`` beside ``NAME.zip``; for
    the model a run chose on its evaluations (``NAME_best.zip``) without a ``NAME_best.yaml``
    of its own, the run's ``NAME.yaml`` (the same run wrote both)."""
    model_path = Path(model_path)
    config_path = model_path.parent / f"{model_path.name.removesuffix('.zip')}.yaml"
    run_name = chosen_run_name(model_path)
    run_path = model_path.parent / f"{run_name}.yaml"
    if not config_path.exists() and run_name is not None and run_path.exists():
        return run_path
    return config_path


def load_run_config(model_path: str | Path) -> dict[str, Any]:
    """The resolved run configuration written beside a trained model (``NAME.yaml``, see
    :func:`run_config_path`)."""
    model_path = Path(model_path)
    stem = model_path.name.removesuffix(".zip")
    config_path = run_config_path(model_path)
    if not config_path.exists():
        zip_path = model_path.parent / f"{stem}.zip"
        if not model_path.exists() and not zip_path.exists():
            # The model is what was asked for: say that it is missing, not its YAML.
            raise FileNotFoundError(f"{zip_path} not found: there is no model file there")
        raise ValueError(
            f"{config_path} not found: sb3-uav writes it beside every model it trains; it "
            "tells which learner and scenario the model belongs to"
        )
    return _read_run_config(config_path)


def _read_run_config(config_path: Path) -> dict[str, Any]:
    """The run configuration in ``config_path``, checked: ValueError saying what is wrong."""
    values = read_yaml_mapping(config_path, "the run configuration beside the model")
    where = f"{config_path} (the run configuration beside the model)"
    if "algo" not in values or "scenario" not in values:
        raise ValueError(f"{where} is not an sb3-uav run configuration (no algo and scenario)")
    if not isinstance(values["algo"], str) or values["algo"] not in LEARNERS:
        raise ValueError(f"{where} names the learner {values['algo']!r}; known: {sorted(LEARNERS)}")
    if not isinstance(values["scenario"], dict):
        raise ValueError(f"{where}: scenario must be a mapping of UAVAoIConfig fields")
    if not isinstance(values.get("hyperparams", {}), dict | None):
        raise ValueError(f"{where}: hyperparams must be a mapping, got {values['hyperparams']!r}")
    if "n_envs" in values:
        check_positive_int(values["n_envs"], f"{where}: n_envs")
    try:
        # As a run checks them before training: what a loader builds from them is sound.
        validate_hyperparams(values["algo"], values.get("hyperparams") or {})
    except ValueError as error:
        raise ValueError(f"{where}: {error}") from None
    try:
        UAVAoIConfig.from_dict(values["scenario"])
    except (TypeError, ValueError) as error:
        raise ValueError(f"{where}: scenario: {error}") from None
    return values


def zip_learner(model_path: str | Path) -> Learner:
    """The learner whose model a saved SB3 zip holds, read from the zip's JSON text.

    SB3 stores the policy class (not the algorithm) in the zip's ``data`` JSON, pickled, with
    the class's ``__dict__`` beside it as text (:func:`stored_class`): its module and
    qualified name are read from that text (nothing is unpickled) and name the learner. For
    a policy two learners share (``TD3Policy``: ddpg / td3; ``MADDPGPolicy``: maddpg /
    matd3) the TD3 settings stored beside it (``policy_delay``, target policy smoothing)
    tell them apart. ValueError if the zip holds no sb3-uav learner's model.

    :param model_path: the model file (``.zip`` may be left out).
    """
    path = _zip_path(model_path)
    data = zip_data(path)
    stored = stored_class(data, "policy_class")
    if stored is None:
        raise ValueError(f"{path}: its policy class could not be read from the zip's data")
    candidates = [
        learner for learner in LEARNERS.values() if _class_name(_policy_class(learner)) == stored
    ]
    if not candidates:
        raise ValueError(
            f"{path} holds a {stored[1]} model ({stored[0]}), which no sb3-uav learner trains "
            f"({', '.join(sorted(LEARNERS))})"
        )
    smoothed = _smooths(_zip_updates(path, data))
    same = [learner for learner in candidates if _smooths(_updates(learner.algorithm)) == smoothed]
    return (same or candidates)[0]


def zip_data(path: Path) -> dict[str, Any]:
    """The ``data`` JSON of a model zip as it is stored: pickled entries stay text.

    :param path: the model file.
    :raises ValueError: it is not an SB3 model file.
    """
    try:
        with zipfile.ZipFile(path) as archive:
            data = json.loads(archive.read("data"))
    except (OSError, zipfile.BadZipFile, KeyError, UnicodeDecodeError, ValueError) as error:
        raise ValueError(f"{path} is not a Stable-Baselines3 model file ({error})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path} is not a Stable-Baselines3 model file (its data is no mapping)")
    return data


def serialized_keys(data: dict[str, Any]) -> list[str]:
    """The keys of a zip's ``data`` whose values SB3 stored as pickles (``:serialized:``)."""
    return [key for key, value in data.items() if isinstance(value, dict) and SERIALIZED in value]


def stored_class(data: dict[str, Any], key: str) -> tuple[str, str] | None:
    """``(module, qualified name)`` of the class a zip's ``data`` pickles under ``key``, read
    from the text SB3 writes beside the pickle, or None if that text does not tell.

    SB3 writes a class's ``__dict__`` as text: ``__module__``, and for each method the class
    defines its repr, ``<function QUALNAME.method at 0x...>`` (the ``__qualname__`` itself is
    no ``__dict__`` entry; it is used when present). All must name the same class.

    :param data: the zip's data (:func:`zip_data`).
    :param key: its entry, e.g. ``"policy_class"``.
    """
    entry = data.get(key)
    if not isinstance(entry, dict) or not isinstance(entry.get("__module__"), str):
        return None
    names = {
        match.group(1)
        for value in entry.values()
        if isinstance(value, str) and (match := _METHOD_REPR.fullmatch(value))
    }
    if isinstance(entry.get("__qualname__"), str):
        names.add(entry["__qualname__"])
    if len(names) != 1:
        return None
    return entry["__module__"], names.pop()


def _class_name(cls: type) -> tuple[str, str]:
    return cls.__module__, cls.__qualname__


def _zip_path(model_path: str | Path) -> Path:
    path = Path(model_path)
    if not path.exists() and path.suffix != ".zip" and path.with_name(f"{path.name}.zip").exists():
        return path.with_name(f"{path.name}.zip")
    if not path.exists():
        raise FileNotFoundError(f"{path} not found: there is no model file there")
    return path


def _policy_class(learner: Learner) -> type:
    """The policy class of ``learner`` (an SB3 alias such as ``"MlpPolicy"`` resolved)."""
    if isinstance(learner.policy, str):
        return learner.algorithm.policy_aliases[learner.policy]
    return learner.policy


_UPDATE_SETTINGS = {"policy_delay": 1, "target_policy_noise": 0.0, "target_noise_clip": 0.0}
"""TD3's settings that tell it from DDPG (and MATD3 from MADDPG), with DDPG's values."""


Updates = tuple[float, float, float]
"""The values of :data:`_UPDATE_SETTINGS`, in its order."""


def _updates(algorithm: type[BaseAlgorithm], hyperparams: dict[str, Any] | None = None) -> Updates:
    """``algorithm``'s :data:`_UPDATE_SETTINGS`: those of ``hyperparams`` (a run record's)
    that are numbers, else its constructor's defaults; DDPG's values for an algorithm that
    takes none of them (SB3's DDPG fixes them)."""
    settings = hyperparams or {}
    values: list[float] = []
    for name, fixed in _UPDATE_SETTINGS.items():
        default = _default(algorithm, name)
        given = settings.get(name)
        value = fixed if default is None else given if _is_number(given) else default
        values.append(float(value))
    delay, noise, clip = values
    return delay, noise, clip


def _zip_updates(path: Path, data: dict[str, Any]) -> Updates:
    """The :data:`_UPDATE_SETTINGS` a model zip's data holds (checked to be numbers)."""
    delay, noise, clip = [
        data_number(path, data, name, fixed, integer=name == "policy_delay")
        for name, fixed in _UPDATE_SETTINGS.items()
    ]
    return delay, noise, clip


def _smooths(updates: Updates) -> bool:
    """Whether ``updates`` are TD3's (delayed updates or target smoothing), not DDPG's."""
    delay, noise, clip = updates
    return delay > 1 or (noise > 0 and clip > 0)


def _describe(updates: Updates) -> str:
    delay, noise, clip = updates
    smoothing = (
        f"target smoothing {noise:g} clipped at {clip:g}" if noise > 0 and clip > 0 else None
    )
    return f"policy_delay {delay:g}, {smoothing or 'no target smoothing'}"


def model_objects(
    path: Path, data: dict[str, Any], learner: Learner, record: dict[str, Any] | None
) -> dict[str, Any]:
    """SB3's ``custom_objects`` for every pickled entry of a model zip, rebuilt from data: the
    run record and the registry, or the zip's JSON text where there is no record.

    With the run record (``NAME.yaml``, or ``TrainingRun.to_dict()``): the spaces are the
    learner's view of the recorded scenario (checked against the shapes and dtypes the zip
    states), ``policy_class`` is the learner's, ``action_noise``, ``train_freq``,
    ``policy_kwargs`` and ``learning_rate`` come from the recorded hyperparameters as
    training built them (``sb3_kwargs``; a noise schedule continues at the zip's step
    count, one copy per slot), ``imitation_result`` from the recorded imitation settings and
    the zip's numbers.
    Without one, the policy class and the spaces are read from the zip's JSON text, and the
    exploration settings the text does not hold (``action_noise``, ``train_freq``) are the
    algorithm's defaults (logged): the model predicts as trained. In both, SB3 sets
    ``lr_schedule`` from the learning rate again, chooses the replay buffer class as its
    constructor did (None) and resets the rollout state (last observations, episode info
    buffers) at the next ``learn``.

    :param path: the model file (for messages).
    :param data: its data (:func:`zip_data`).
    :param learner: the learner it holds.
    :param record: the run record, or None for a model saved from plain Python.
    :raises UntrustedModelError: an entry cannot be rebuilt (``--trust-model`` loads it).
    :raises ValueError: the record does not describe the zip (its spaces differ).
    """
    keys = serialized_keys(data)
    if record is None:
        rebuilt = _objects_from_zip(data, learner, keys)
    else:
        rebuilt = _objects_from_record(path, data, learner, record, keys)
    rollout_state = {
        "_last_obs": None,
        "_last_original_obs": None,
        "_last_episode_starts": None,
        "ep_info_buffer": None,
        "ep_success_buffer": None,
        "replay_buffer_class": None,
        "rollout_buffer_class": None,
    }
    learning_rate = data.get("learning_rate")
    if "learning_rate" in rebuilt:
        learning_rate = rebuilt["learning_rate"]
    if _is_number(learning_rate):
        rebuilt["lr_schedule"] = FloatSchedule(float(learning_rate))
    objects = {}
    missing = []
    for key in keys:
        if key in rebuilt:
            objects[key] = rebuilt[key]
        elif key in rollout_state:
            objects[key] = rollout_state[key]
        else:
            missing.append(key)
    if missing:
        raise UntrustedModelError(
            f"{path} holds pickled {', '.join(missing)} that sb3-uav does not rebuild from "
            f"{'its NAME.yaml' if record is not None else 'its data (it has no NAME.yaml)'}; "
            f"{TRUST_MODEL_NOTE}"
        )
    return objects


def _objects_from_record(
    path: Path, data: dict[str, Any], learner: Learner, record: dict[str, Any], keys: list[str]
) -> dict[str, Any]:
    config = UAVAoIConfig.from_dict(record["scenario"])
    hyperparams = record.get("hyperparams") or {}
    view = make_view(learner, config, with_state=reads_state(hyperparams))
    action_space = learner_action_space(learner, view)
    spaces = {"observation_space": view.observation_space, "action_space": action_space}
    for key, space in spaces.items():
        entry = data.get(key)
        stated = (entry.get("_shape"), entry.get("dtype")) if isinstance(entry, dict) else None
        if stated is not None and stated != (list(space.shape), str(space.dtype)):
            raise ValueError(
                f"{path}: its {key} (shape {stated[0]}, {stated[1]}) is not the one its run "
                f"record gives {learner.name} ({list(space.shape)}, {space.dtype}): the model "
                "and its NAME.yaml do not belong together"
            )
    kwargs = sb3_kwargs(
        hyperparams,
        action_shape=action_space.shape,
        env_copies=int(record.get("n_envs", 1)),
        episode_length=config.episode_length,
    )
    noise = kwargs.get("action_noise")
    slots = max(int(data.get("n_envs", 1)), 1)
    if isinstance(noise, ScheduledActionNoise):
        # The schedule counts one call per vector step (of n_envs slots) since training began.
        noise.num_calls = int(data.get("num_timesteps", 0)) // slots
    if noise is not None and slots > 1:
        # As SB3's learn() left it: one copy per slot.
        noise = VectorizedActionNoise(noise, slots)
    rebuilt = {
        **spaces,
        "policy_class": _policy_class(learner),
        "action_noise": noise,
        "train_freq": kwargs.get("train_freq", _default(learner.algorithm, "train_freq")),
        "policy_kwargs": scenario_policy_kwargs(learner, kwargs.get("policy_kwargs"), config),
        # PPO's clipping range (a schedule SB3 pickles; it rebuilds one from the number).
        "clip_range": kwargs.get("clip_range", _default(learner.algorithm, "clip_range")),
    }
    if _is_number(kwargs.get("learning_rate")):
        rebuilt["learning_rate"] = kwargs["learning_rate"]
    if "target_entropy" in keys:
        # TQC's entropy target, which SB3 pickles as a numpy float: "auto" is -dim(action).
        target = kwargs.get("target_entropy", "auto")
        dimension = float(np.prod(action_space.shape))
        rebuilt["target_entropy"] = np.float32(-dimension if target == "auto" else target)
    imitation = hyperparams.get("imitation")
    if "imitation_result" in keys and imitation is not None:
        from sb3_uav.imitation import ImitationResult, ImitationSpec

        entry = data["imitation_result"]
        numbers_ = [entry.get(name) for name in ("samples", "final_loss", "cpu_seconds")]
        if all(_is_number(value) for value in numbers_):
            samples, final_loss, cpu_seconds = numbers_
            rebuilt["imitation_result"] = ImitationResult(
                ImitationSpec.from_mapping(imitation), int(samples), final_loss, cpu_seconds
            )
    return rebuilt


def _objects_from_zip(data: dict[str, Any], learner: Learner, keys: list[str]) -> dict[str, Any]:
    rebuilt: dict[str, Any] = {}
    policy_class = _policy_class(learner)
    if stored_class(data, "policy_class") == _class_name(policy_class):
        rebuilt["policy_class"] = policy_class
    for key in ("observation_space", "action_space"):
        space = _box_from_text(data.get(key))
        if space is not None:
            rebuilt[key] = space
    defaults = {
        key: _default(learner.algorithm, key)
        for key in ("action_noise", "train_freq", "clip_range")
    }
    kept = sorted(set(defaults) & set(keys))
    if kept:
        logger.warning(
            f"a model without its NAME.yaml: its {' and '.join(kept)} are not in its data as "
            f"text and are {learner.algorithm.__name__}'s defaults; it predicts as trained"
        )
    return {**rebuilt, **defaults}


def _box_from_text(entry: Any) -> spaces.Box | None:
    """The Box space SB3 wrote as text beside its pickle (shape, dtype, bounds), or None if
    the text does not give it exactly (another space, summarised or rounded bounds)."""
    if not isinstance(entry, dict) or entry.get(":type:") != str(spaces.Box):
        return None
    shape, dtype = entry.get("_shape"), entry.get("dtype")
    if not isinstance(shape, list) or not all(isinstance(size, int) for size in shape):
        return None
    try:
        dtype = np.dtype(dtype)
        bounds = []
        for name in ("low", "high"):
            text = entry.get(name)
            if not isinstance(text, str):
                return None
            values = text.replace("[", " ").replace("]", " ").split()
            bound = np.array(values, dtype=dtype).reshape(shape)
            # The text is numpy's str of the bound: only an exact round trip is the bound.
            if str(bound) != text:
                return None
            bounds.append(bound)
        return spaces.Box(bounds[0], bounds[1], dtype=dtype)
    except (AttributeError, TypeError, ValueError):
        return None


def _is_number(value: object) -> TypeGuard[numbers.Real]:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _default(algorithm: type[BaseAlgorithm], name: str, missing: Any = None) -> Any:
    """The default of ``algorithm``'s constructor argument ``name`` (``missing`` if none)."""
    parameter = inspect.signature(algorithm.__init__).parameters.get(name)
    return missing if parameter is None else parameter.default


def load_sb3_model(
    path: str | Path,
    learner: Learner,
    record: dict[str, Any] | None,
    trust_model: bool = False,
    **load_kwargs: Any,
) -> BaseAlgorithm:
    """``learner.algorithm.load(path, **load_kwargs)`` without unpickling the zip's data.

    Every pickled entry of the zip's ``data`` is rebuilt from data (:func:`model_objects`)
    and passed as SB3's ``custom_objects``, which SB3 uses instead of unpickling; a zip with
    an entry that cannot be rebuilt is refused (:class:`UntrustedModelError`). The weights
    are read with ``torch.load(weights_only=True)`` by SB3 either way.

    :param path: the model file.
    :param learner: the learner it holds.
    :param record: its run record (``NAME.yaml`` as a mapping, or ``TrainingRun.to_dict()``),
        None for a model saved from plain Python.
    :param trust_model: load it the SB3 way, unpickling its data: this runs code from the
        file (logged), for models one trusts that hold objects sb3-uav does not rebuild.
    :param load_kwargs: passed to SB3's ``load`` (``env``, ``device``, ...).
    """
    path = _zip_path(path)
    data = zip_data(path)
    check_zip_entries(path, data, learner.algorithm)
    if record is not None:
        # ddpg / td3 and maddpg / matd3 share a policy class: their update settings tell them.
        recorded, stored = (
            _updates(learner.algorithm, record.get("hyperparams")),
            _zip_updates(path, data),
        )
        if _smooths(recorded) != _smooths(stored):
            raise ValueError(
                f"{path} holds a {zip_learner(path).name} model ({_describe(stored)}) but its "
                f"run record labels it {learner.name} ({_describe(recorded)}): the two files do "
                "not belong together"
            )
    objects = None
    if trust_model:
        logger.warning(
            f"--trust-model: loading {path} the Stable-Baselines3 way, which unpickles its "
            "data and runs code from the file"
        )
    else:
        objects = model_objects(path, data, learner, record)
    try:
        return fast_algorithm(learner.algorithm).load(path, custom_objects=objects, **load_kwargs)
    except (RuntimeError, KeyError, AttributeError) as error:
        # torch's load_state_dict (a size mismatch), SB3's set_parameters (an entry it lacks).
        raise ValueError(
            f"{path}: its weights do not fit the {learner.name} model its data describes "
            f"({first_line(error)}{detail(error)})"
        ) from None


def load_model(
    model_path: str | Path, device: str = "cpu", trust_model: bool = False
) -> tuple[BaseAlgorithm, Learner, UAVAoIConfig | None]:
    """Load a trained model with its learner and training scenario.

    For a model ``sb3-uav train`` wrote, both come from the run configuration beside it
    (``NAME.yaml``), which is checked against the zip: ValueError when the YAML is invalid or
    its learner is not the one the zip holds (:func:`zip_learner`), e.g. a DDPG model
    labelled maddpg. For a model saved from plain Python (``model.save``, no YAML) the
    learner comes from the zip and the scenario is ``None`` (unknown).

    The zip is read as data: what SB3 pickles in it is rebuilt from the YAML, the registry
    and the zip's JSON text (:func:`load_sb3_model`), and a zip holding something else is
    refused (:class:`UntrustedModelError`, a ValueError) unless ``trust_model``.

    :param model_path: the model file.
    :param device: torch device.
    :param trust_model: load the zip the SB3 way, unpickling its data: this runs code from
        the file (``--trust-model``).
    """
    model, learner, record = load_recorded_model(model_path, device, trust_model)
    return model, learner, None if record is None else UAVAoIConfig.from_dict(record["scenario"])


def load_recorded_model(
    model_path: str | Path, device: str = "cpu", trust_model: bool = False
) -> tuple[BaseAlgorithm, Learner, dict[str, Any] | None]:
    """:func:`load_model`, with the run record it read and checked (None: no ``NAME.yaml``)
    in place of the scenario: for a caller that needs more of the record (the resolver,
    ``sb3_uav.analysis.methods``: its message channel) without reading ``NAME.yaml`` again.
    """
    path = _zip_path(model_path)
    held = zip_learner(path)
    config_path = run_config_path(path)
    learner = held
    record = None
    if config_path.exists():
        record = load_run_config(path)
        learner = get_learner(record["algo"])
        if _policy_class(learner) is not _policy_class(held):
            raise ValueError(
                f"{config_path} labels the model {learner.name} ({learner.algorithm.__name__} "
                f"with {_policy_class(learner).__name__}) but {path} holds a "
                f"{_policy_class(held).__name__} model ({held.name}): the two files do not "
                "belong together"
            )
    return load_sb3_model(path, learner, record, trust_model, device=device), learner, record


OPTIMIZER_SUFFIX = ".optimizer.pth"
"""How SB3 names an optimizer's state in a model zip (``actor.optimizer.pth``, ...)."""


def strip_optimizer_state(path: str | Path, out: str | Path | None = None) -> Path:
    """Write ``path``'s model without its optimizers' moments: a model to ship, about half the
    size of an off-policy zip, that acts exactly as the original.

    Every entry of the zip is copied byte for byte, but each optimizer's state dict, whose
    per-parameter state (Adam's step counts and moment estimates) is replaced by none, the
    state of a fresh optimizer; its ``param_groups`` (learning rate, betas, ...) stay. So
    ``load_model`` and SB3's ``load`` read it as they read any zip, the policy's weights are
    the original's, and training it further starts Adam's moments afresh. The write is
    atomic. ``NAME.yaml`` beside it is not touched (copy it with the zip).

    :param path: the model zip.
    :param out: where to write (default: over ``path``).
    :raises ValueError: ``path`` is no SB3 model zip (it has no ``data`` entry).
    :return: the path written.
    """
    import io

    import torch as th

    from sb3_uav.files import atomic_write

    source = _zip_path(path)
    target = Path(out) if out is not None else source
    with zipfile.ZipFile(source) as archive:
        names = archive.namelist()
        if "data" not in names:
            raise ValueError(f"{source} is not a Stable-Baselines3 model zip (no data entry)")
        entries = {name: archive.read(name) for name in names}
    for name in names:
        if name.endswith(OPTIMIZER_SUFFIX):
            state = th.load(io.BytesIO(entries[name]), map_location="cpu", weights_only=True)
            buffer = io.BytesIO()
            th.save({**state, "state": {}}, buffer)
            entries[name] = buffer.getvalue()
    with atomic_write(target) as temporary, zipfile.ZipFile(temporary, "w") as archive:
        for name in names:
            archive.writestr(name, entries[name])
    return target
