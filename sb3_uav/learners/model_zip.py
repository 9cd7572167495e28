"""Checks of a saved model zip's contents before SB3 loads it, so that a tampered file is one
line (ValueError) rather than a traceback from deep inside SB3 or torch (issue 30.19): each
``.pth`` entry one SB3 writes and reads as weights, the numbers of its ``data`` numbers; and
the weights-only reader of those entries and of a run's warm-start clone (``NAME_clone.pth``)."""

from __future__ import annotations

import inspect
import io
import numbers
import pickle
import re
import zipfile
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

from stable_baselines3.common.base_class import BaseAlgorithm

if TYPE_CHECKING:
    import torch as th

__all__ = [
    "CloneFileError",
    "check_zip_entries",
    "data_number",
    "detail",
    "first_line",
    "read_clone",
    "read_weights",
]

_WEIGHT_ENTRY = re.compile(r"(policy|pytorch_variables|[A-Za-z_][\w.]*[._]optimizer)\.pth")
"""The ``.pth`` entries SB3 writes: the policy, the torch variables, the optimizers' states."""


def first_line(error: BaseException) -> str:
    """``Type: first line of the message`` (at most 200 characters)."""
    text = str(error).strip()
    line = text.splitlines()[0] if text else ""
    if len(line) > 200:
        line = line[:197] + "..."
    return f"{type(error).__name__}: {line}" if line else type(error).__name__


def detail(error: BaseException) -> str:
    """The first line after the first of ``error``'s message (torch's first size mismatch)."""
    lines = [line.strip() for line in str(error).splitlines()[1:] if line.strip()]
    if not lines:
        return ""
    return f" {lines[0][:157]}..." if len(lines[0]) > 160 else f" {lines[0]}"


def data_number(
    path: Path, data: dict[str, Any], name: str, default: float, integer: bool = False
) -> float:
    """``data[name]`` (``default`` if absent), checked to be a number (an integer >= 1 with
    ``integer``); ValueError naming the file and the key otherwise."""
    value = data.get(name, default)
    if integer:
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValueError(f"{path}: its data's {name} is {value!r}, not an integer >= 1")
    elif isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{path}: its data's {name} is {value!r}, not a number")
    return value


def read_weights(source: Path | IO[bytes], where: str) -> Any:
    """What ``torch.load(source, weights_only=True)`` reads: tensors and plain containers
    only, so nothing in the file runs.

    :param source: a ``.pth`` file, or its bytes as a file object.
    :param where: what it is, to start the message (``"PATH: its policy.pth"``).
    :raises ValueError: one line, when torch refuses it (pickled objects, corrupt bytes).
    """
    import torch as th

    try:
        return th.load(source, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError:
        raise ValueError(
            f"{where} does not read as weights: torch.load(weights_only=True) refuses it (it "
            "pickles other objects than tensors, or it is corrupt)"
        ) from None
    except Exception as error:  # whatever else a tampered file makes torch raise
        raise ValueError(f"{where} does not read as weights ({first_line(error)})") from None


def check_zip_entries(path: Path, data: dict[str, Any], algorithm: type[BaseAlgorithm]) -> None:
    """Raise ValueError (one line) unless each ``.pth`` entry of the model zip ``path`` is one
    SB3 writes and reads as weights (``torch.load(weights_only=True)``, as SB3 loads it), and
    the numbers of ``data`` that SB3 uses as they are (``n_envs``, ``policy_delay``, the
    constructor's numeric arguments such as ``target_policy_noise``) are numbers.

    :param path: the model file.
    :param data: its data (``sb3_uav.learners.model_files.zip_data``).
    :param algorithm: the algorithm that is to load it.
    """
    with zipfile.ZipFile(path) as archive:
        for name in archive.namelist():
            if not name.endswith(".pth"):
                continue
            if not _WEIGHT_ENTRY.fullmatch(name):
                raise ValueError(
                    f"{path} holds {name}, an entry no {algorithm.__name__} model saves (SB3 "
                    "writes policy.pth, pytorch_variables.pth and its optimizers' states)"
                )
            read_weights(io.BytesIO(archive.read(name)), f"{path}: its {name}")
    data_number(path, data, "n_envs", 1, integer=True)
    data_number(path, data, "policy_delay", 1, integer=True)
    pickled = {key for key, value in data.items() if isinstance(value, dict)}
    for name, default in _constructor_defaults(algorithm).items():
        if name in data and name not in pickled and not isinstance(default, bool):
            if isinstance(default, int | float):
                data_number(path, data, name, default)


def _constructor_defaults(algorithm: type[BaseAlgorithm]) -> dict[str, Any]:
    """The defaults of ``algorithm``'s constructor arguments, those of its bases included
    (MATD3 passes most of MADDPG's on in ``**kwargs``)."""
    defaults: dict[str, Any] = {}
    for cls in algorithm.__mro__:
        if "__init__" not in vars(cls):
            continue
        for name, parameter in inspect.signature(vars(cls)["__init__"]).parameters.items():
            if parameter.default is not inspect.Parameter.empty:
                defaults.setdefault(name, parameter.default)
    return defaults


class CloneFileError(ValueError):
    """A run's saved warm-start clone (``NAME_clone.pth``) does not read as its actor's
    weights: a resume cannot keep the objective's reference."""


def read_clone(path: Path, actor: th.nn.Module) -> th.nn.Module:
    """The frozen clone a run saved at ``path`` (``bc_reference: clone``): a
    :func:`sb3_uav.imitation.frozen_copy` of ``actor`` with the file's weights, read with
    ``torch.load(weights_only=True)``, so nothing in the file runs.

    :param path: the run's ``NAME_clone.pth``.
    :param actor: the resumed model's actor (the clone's network).
    :raises CloneFileError: one line naming the file and what to do, when it pickles other
        objects than tensors, is corrupt, or holds weights of another network.
    """
    from sb3_uav.imitation import frozen_copy

    redo = "a resume cannot rebuild the warm start's actor: train again with --overwrite"
    try:
        state = read_weights(path, str(path))
    except ValueError as error:
        raise CloneFileError(f"{error}; {redo}") from None
    reference = frozen_copy(actor)
    try:
        reference.load_state_dict(state)
    except Exception as error:  # torch's size mismatch, missing keys, a non-mapping
        raise CloneFileError(
            f"{path}: its weights do not fit the run's actor ({first_line(error)}"
            f"{detail(error)}); {redo}"
        ) from None
    return reference
