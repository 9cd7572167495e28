"""Named scenarios: ``UAVAoIConfig`` values as YAML data shipped with the package.

``paper.yaml`` holds the paper's section IV values (and this project's documented choices
where the paper gives none); it equals ``UAVAoIConfig()``. ``authors-code.yaml`` holds the
scenario the authors' public code runs: the instant uplink, 3 observed SNs, a 100 m area, a
10 m radius, a 50 m altitude, their LoS constants and their energy weighting
(docs/environment.md compares the two field by field).

A scenario is the world and its reward; ``aoi_weight`` (lambda, swept by the paper's Fig. 4
and by the benchmark's grid) and ``reward_mode`` (what a learner is trained on) are not part
of one, so they keep their defaults unless the command line or the caller sets them.

``load_scenario("authors-code")`` from Python, ``--config authors-code`` on the command line
(``sb3_uav.cli_args.config_from_args``): both read a scenario through
:func:`scenario_values`, which also accepts the path of a YAML file of one's own.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any

from sb3_uav.envs.config import UAVAoIConfig
from sb3_uav.files import read_yaml_mapping

__all__ = ["load_scenario", "scenario_label", "scenario_names", "scenario_values"]


def scenario_names() -> list[str]:
    """The built-in scenarios' names, sorted: the stems of this package's ``*.yaml`` files."""
    files = resources.files(__name__).iterdir()
    return sorted(f.name.removesuffix(".yaml") for f in files if f.name.endswith(".yaml"))


def scenario_values(name_or_path: str | Path, what: str = "scenario") -> dict[str, Any]:
    """The ``UAVAoIConfig`` fields a scenario sets, as read from its YAML (data only).

    :param name_or_path: a built-in name (``"paper"``, ``"authors-code"``) or the path of a
        YAML mapping of fields. A name is looked up first: a file of one's own named like a
        built-in scenario is reached as ``./paper``.
    :param what: what the argument is, to start the messages (``"--config"``).
    :raises ValueError: naming ``what``: neither a built-in name nor a readable YAML mapping.
    """
    text = str(name_or_path)
    if text in scenario_names():
        resource = resources.files(__name__).joinpath(f"{text}.yaml")
        with resources.as_file(resource) as path:
            return read_yaml_mapping(path, f"{what} {text!r} (built-in scenario)")
    path = Path(name_or_path)
    if not path.exists() and path.suffix == "" and path.parent == Path("."):
        # A bare word that is no built-in name: most likely a mistyped one.
        raise ValueError(
            f"{what} {text!r} is neither a built-in scenario ({', '.join(scenario_names())}) "
            "nor a file"
        )
    values = read_yaml_mapping(path, what)
    keys = [key for key in values if not isinstance(key, str)]
    if keys:
        raise ValueError(
            f"{what} {text!r}: its keys must be UAVAoIConfig field names, got {keys[:5]}"
        )
    return values


def load_scenario(name_or_path: str | Path, **changes: Any) -> UAVAoIConfig:
    """The ``UAVAoIConfig`` of a scenario, with ``changes`` applied (validated like the
    constructor).

    :param name_or_path: as in :func:`scenario_values`.
    :param changes: config fields to change, e.g. ``aoi_weight=0.3``.
    :raises ValueError: the scenario cannot be read, or holds (or ``changes`` give) an unknown
        field or an invalid value.
    """
    return UAVAoIConfig.from_dict({**scenario_values(name_or_path), **changes})


NOT_A_SCENARIO = ("aoi_weight", "reward_mode")
"""Fields no scenario sets (the module's docstring): :func:`scenario_label` ignores them."""


def scenario_label(config: UAVAoIConfig, most: int = 4) -> str:
    """The scenario ``config`` is, named for a table's title: a built-in scenario's name
    (``"authors-code"``), or the closest one with its changed fields (``"paper with
    num_uavs=3, wind_std_mps=1"``). ``aoi_weight`` and ``reward_mode`` are no part of a
    scenario and not compared.

    :param config: the scenario evaluated.
    :param most: changed fields named at most; the rest are counted.
    """
    values = config.to_dict()
    best: tuple[int, str, list[str]] | None = None
    for name in scenario_names():
        base = load_scenario(name).to_dict()
        changed = [
            f"{key}={value:g}" if isinstance(value, float) else f"{key}={value}"
            for key, value in values.items()
            if key not in NOT_A_SCENARIO and base.get(key) != value
        ]
        if best is None or len(changed) < best[0]:
            best = (len(changed), name, changed)
    assert best is not None  # the package ships scenarios
    _, name, changed = best
    if not changed:
        return name
    more = f" and {len(changed) - most} more" if len(changed) > most else ""
    return f"{name} with {', '.join(changed[:most])}{more}"
