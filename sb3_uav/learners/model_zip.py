"""Checks of a saved model zip's contents before SB3 loads it, so that a tampered file is one
line (ValueError) rather than a traceback from deep inside SB3 or torch (issue 30.19): each
``.pth`` entry one SB3 writes and reads as weights, the numbers of its ``data`` numbers."""

from __future__ import annotations

import inspect
import io
import numbers
import pickle
import re
import zipfile
from pathlib import Path
from typing import Any

from stable_baselines3.common.base_class import BaseAlgorithm

__all__ = ["check_zip_entries", "data_number", "first_line"]

_WEIGHT_ENTRY = re.compile(r"(policy|pytorch_variables|[A-Za-z_][\w.]*[._]optimizer)\.pth")
"""The ``.pth`` entries SB3 writes: the policy, the torch variables, the optimizers' states."""


def first_line(error: BaseException) -> str:
    """``Type: first line of the message`` (at most 200 characters)."""
    text = str(error).strip()
    line = text.splitlines()[0] if text else ""
    if len(line) > 200:
        line = line[:197] + "..."
    return f"{type(error).__name__}: {line}" if line else type(error).__name__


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


def check_zip_entries(path: Path, data: dict[str, Any], algorithm: type[BaseAlgorithm]) -> None:
    """Raise ValueError (one line) unless each ``.pth`` entry of the model zip ``path`` is one
    SB3 writes and reads as weights (``torch.load(weights_only=True)``, as SB3 loads it), and
    the numbers of ``data`` that SB3 uses as they are (``n_envs``, ``policy_delay``, the
    constructor's numeric arguments such as ``target_policy_noise``) are numbers.

    :param path: the model file.
    :param data: its data (``sb3_uav.learners.model_files.zip_data``).
    :param algorithm: the algorithm that is to load it.
    """
    import torch as th

    with zipfile.ZipFile(path) as archive:
        for name in archive.namelist():
            if not name.endswith(".pth"):
                continue
            if not _WEIGHT_ENTRY.fullmatch(name):
                raise ValueError(
                    f"{path} holds {name}, an entry no {algorithm.__name__} model saves (SB3 "
                    "writes policy.pth, pytorch_variables.pth and its optimizers' states)"
                )
            try:
                th.load(io.BytesIO(archive.read(name)), map_location="cpu", weights_only=True)
            except pickle.UnpicklingError:
                raise ValueError(
                    f"{path}: its {name} does not read as weights: torch.load(weights_only=True) "
                    "refuses it (it pickles other objects than tensors, or it is corrupt)"
                ) from None
            except Exception as error:  # whatever else a tampered file makes torch raise
                raise ValueError(
                    f"{path}: its {name} does not read as weights ({first_line(error)})"
                ) from None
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
