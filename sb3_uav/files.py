"""Reading and writing the project's files: YAML mappings, written and read safely."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml


def read_yaml_mapping(path: str | Path, what: str) -> dict[str, Any]:
    """The mapping a YAML file holds; an empty file holds an empty one.

    :param path: the file.
    :param what: what the file is, to start the messages: ``"--config"``, ``"preset file"``.
    :raises ValueError: saying what is wrong, naming ``what`` and ``path``: the file cannot be
        read (e.g. it is missing), is not valid YAML, or holds something else than a mapping.
    """
    where = f"{what} {str(path)!r}"
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as error:
        raise ValueError(f"cannot read {where}: {error.strerror or error}") from None
    try:
        # safe_load: these files are data, never code.
        values = yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise ValueError(f"{where} is not valid YAML: {error}") from None
    if values is None:
        return {}
    if not isinstance(values, dict):
        raise ValueError(f"{where} must hold a mapping, got {type(values).__name__}")
    return values
