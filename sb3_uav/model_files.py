"""Reading trained models: the learner a zip holds, its run record (``NAME.yaml``) and the
model with its learner and scenario.
"""

from __future__ import annotations

import inspect
import json
import zipfile
from pathlib import Path
from typing import Any

from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.save_util import json_to_data

from sb3_uav.envs.config import UAVAoIConfig
from sb3_uav.envs.uav_aoi.message_channel import MessageChannel
from sb3_uav.files import read_yaml_mapping
from sb3_uav.registry import LEARNERS, Learner, get_learner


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


def load_run_config(model_path: str | Path) -> dict[str, Any]:
    """The resolved run configuration written beside a trained model (``NAME.yaml``)."""
    model_path = Path(model_path)
    stem = model_path.name.removesuffix(".zip")
    config_path = model_path.parent / f"{stem}.yaml"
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
    if values["algo"] not in LEARNERS:
        raise ValueError(f"{where} names the learner {values['algo']!r}; known: {sorted(LEARNERS)}")
    if not isinstance(values["scenario"], dict):
        raise ValueError(f"{where}: scenario must be a mapping of UAVAoIConfig fields")
    try:
        UAVAoIConfig.from_dict(values["scenario"])
    except (TypeError, ValueError) as error:
        raise ValueError(f"{where}: scenario: {error}") from None
    return values


def zip_learner(model_path: str | Path) -> Learner:
    """The learner whose model a saved SB3 zip holds, read from the zip itself.

    SB3 stores the policy class (not the algorithm) in the zip's ``data`` JSON: it names the
    learner, and for a policy two learners share (``TD3Policy``: ddpg / td3; ``MADDPGPolicy``:
    maddpg / matd3) the TD3 settings stored beside it (``policy_delay``, target policy
    smoothing) tell them apart. ValueError if the zip holds no sb3-uav learner's model.

    :param model_path: the model file (``.zip`` may be left out).
    """
    path = _zip_path(model_path)
    try:
        with zipfile.ZipFile(path) as archive:
            data = json.loads(archive.read("data"))
        stored = json.dumps({"policy_class": data["policy_class"]})
        policy_class = json_to_data(stored).get("policy_class")
    except (zipfile.BadZipFile, KeyError, json.JSONDecodeError) as error:
        raise ValueError(f"{path} is not a Stable-Baselines3 model file ({error})") from None
    if not isinstance(policy_class, type):
        raise ValueError(f"{path}: its policy class could not be read (is its package installed?)")
    candidates = [
        learner for learner in LEARNERS.values() if _policy_class(learner) is policy_class
    ]
    if not candidates:
        raise ValueError(
            f"{path} holds a {policy_class.__name__} model, which no sb3-uav learner trains "
            f"({', '.join(sorted(LEARNERS))})"
        )
    smoothed = int(data.get("policy_delay", 1)) > 1 or (
        float(data.get("target_policy_noise", 0.0)) > 0
        and float(data.get("target_noise_clip", 0.0)) > 0
    )
    same = [learner for learner in candidates if _smooths(learner.algorithm) == smoothed]
    return (same or candidates)[0]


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


def _smooths(algorithm: type[BaseAlgorithm]) -> bool:
    """Whether ``algorithm``'s defaults are TD3's (delayed updates or target smoothing)."""
    parameters = inspect.signature(algorithm.__init__).parameters

    def default(name: str, value: float) -> float:
        parameter = parameters.get(name)
        return value if parameter is None else parameter.default

    return default("policy_delay", 1) > 1 or (
        default("target_policy_noise", 0.0) > 0 and default("target_noise_clip", 0.0) > 0
    )


def load_model(
    model_path: str | Path, device: str = "cpu"
) -> tuple[BaseAlgorithm, Learner, UAVAoIConfig | None]:
    """Load a trained model with its learner and training scenario.

    For a model ``sb3-uav train`` wrote, both come from the run configuration beside it
    (``NAME.yaml``), which is checked against the zip: ValueError when the YAML is invalid or
    its learner is not the one the zip holds (:func:`zip_learner`), e.g. a DDPG model
    labelled maddpg. For a model saved from plain Python (``model.save``, no YAML) the
    learner comes from the zip and the scenario is ``None`` (unknown).

    :param model_path: the model file.
    :param device: torch device.
    """
    path = _zip_path(model_path)
    held = zip_learner(path)
    config_path = path.parent / f"{path.name.removesuffix('.zip')}.yaml"
    config = None
    learner = held
    if config_path.exists():
        values = load_run_config(path)
        learner = get_learner(values["algo"])
        if _policy_class(learner) is not _policy_class(held):
            raise ValueError(
                f"{config_path} labels the model {learner.name} ({learner.algorithm.__name__} "
                f"with {_policy_class(learner).__name__}) but {path} holds a "
                f"{_policy_class(held).__name__} model ({held.name}): the two files do not "
                "belong together"
            )
        config = UAVAoIConfig.from_dict(values["scenario"])
    model = learner.algorithm.load(path, device=device)
    return model, learner, config
