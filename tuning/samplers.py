"""Search spaces as data: one sampler per learner, and the converter to hyperparameters.

Every learner's space is a YAML file ``tuning/spaces/<learner>.yaml`` (its format is described
at the top of ``tuning/spaces/ddpg.yaml``). :func:`load_space` reads and validates one into a
:class:`SearchSpace`; :meth:`SearchSpace.sample` draws the *tuner's* parameters from an Optuna
trial (log learning rate, ``1 - gamma``, log2 batch size...) and :func:`to_hyperparams` turns
them into the hyperparameter mapping ``sb3-uav train --hyperparams`` reads (the format of
``sb3_uav.learners.registry.merge_hyperparams`` / ``sb3_kwargs``), so a trial's stored parameters
are
all that is needed to rebuild its hyperparameters. Paths starting with ``scenario.`` change
the scenario instead (the AoI weight of a Pareto study, ``tuning/spaces/pareto.yaml``).

This module imports no Optuna: a trial is anything with Optuna's ``suggest_*`` methods.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from decimal import Decimal
from importlib import resources
from pathlib import Path
from typing import Any, Protocol

from sb3_uav.files import read_yaml_mapping
from sb3_uav.learners.registry import get_learner

SCENARIO_PREFIX = "scenario."
"""Targets under this prefix are fields of ``sb3_uav.envs.UAVAoIConfig``, not hyperparameters."""

DISTRIBUTIONS = ("float", "int", "categorical")
TRANSFORMS: dict[str, Callable[[Any], Any]] = {
    "one_minus": lambda value: 1.0 - value,
    "exp2": lambda value: 2**value,
}
"""Transforms from the tuner's value to the hyperparameter (``gamma = 1 - value``...)."""

_FLOAT_KEYS = {"low", "high", "log", "step"}
_INT_KEYS = {"low", "high", "log", "step"}
_ENTRY_KEYS = {*DISTRIBUTIONS, "to", "transform", "values"}


class SuggestsParameters(Protocol):
    """The part of ``optuna.Trial`` a space samples from."""

    def suggest_float(
        self, name: str, low: float, high: float, *, step: float | None = None, log: bool = False
    ) -> float: ...

    def suggest_int(
        self, name: str, low: int, high: int, *, step: int = 1, log: bool = False
    ) -> int: ...

    def suggest_categorical(self, name: str, choices: Any) -> Any: ...


@dataclass(frozen=True)
class Parameter:
    """One searched parameter.

    :param name: the Optuna parameter name.
    :param distribution: ``"float"``, ``"int"`` or ``"categorical"``.
    :param arguments: ``{low, high, log, step}`` for float/int, ``{choices}`` for categorical.
    :param target: dotted path of the hyperparameter (or ``scenario.<field>``) it sets.
    :param transform: name in :data:`TRANSFORMS` or None.
    :param values: categorical choice -> the value it stands for, or None.
    """

    name: str
    distribution: str
    arguments: Mapping[str, Any]
    target: str
    transform: str | None = None
    values: Mapping[Any, Any] | None = None

    def suggest(self, trial: SuggestsParameters) -> Any:
        """Draw this parameter from ``trial``."""
        if self.distribution == "categorical":
            return trial.suggest_categorical(self.name, list(self.arguments["choices"]))
        suggest = trial.suggest_float if self.distribution == "float" else trial.suggest_int
        return suggest(self.name, **self.arguments)

    def ends(self) -> tuple[Any, ...]:
        """The draws that bound what this parameter sets: a range's low end and the highest
        value its step reaches, or every choice of a categorical. The transforms are monotonic
        and the hyperparameter checks are bounds, so a range whose ends pass passes whole."""
        if self.distribution == "categorical":
            return tuple(self.arguments["choices"])
        low, high = self.arguments["low"], self.arguments["high"]
        step = self.arguments.get("step")
        if step is not None:
            # Optuna draws low + k * step only (and lowers high to the last of them).
            low_, step_ = Decimal(str(low)), Decimal(str(step))
            high = type(high)((Decimal(str(high)) - low_) // step_ * step_ + low_)
        return (low,) if high == low else (low, high)

    def convert(self, value: Any) -> Any:
        """The hyperparameter value of the tuner's ``value``."""
        if self.values is not None:
            if value not in self.values:
                raise ValueError(
                    f"parameter {self.name!r}: {value!r} is not one of {list(self.values)}"
                )
            value = copy.deepcopy(self.values[value])
        if self.transform is not None:
            value = TRANSFORMS[self.transform](value)
        return value


@dataclass(frozen=True)
class SearchSpace:
    """A learner's search space.

    :param name: what it was read from (for messages).
    :param parameters: the searched parameters, in file order.
    """

    name: str
    parameters: tuple[Parameter, ...]

    def without(self, fixed: Mapping[str, Any]) -> SearchSpace:
        """This space less the parameters whose target ``fixed`` (hyperparameters) sets."""
        kept = tuple(p for p in self.parameters if not has_path(fixed, p.target))
        return SearchSpace(self.name, kept)

    def probes(self) -> list[tuple[str, dict[str, Any]]]:
        """Parameter sets trials can draw that reach every end of every parameter
        (:meth:`Parameter.ends`), each with what it is (for messages): every parameter at its
        first end (a range's low end, a categorical's first choice), then each other end of
        one parameter at a time."""
        base = {p.name: p.ends()[0] for p in self.parameters}
        probes = [("every parameter at its low end or first choice", base)]
        others = ", the others at their low ends or first choices" if len(base) > 1 else ""
        for p in self.parameters:
            probes += [
                (f"{p.name} = {value!r}{others}", {**base, p.name: value}) for value in p.ends()[1:]
            ]
        return probes

    def sample(self, trial: SuggestsParameters) -> dict[str, Any]:
        """The tuner's parameters drawn from ``trial`` (name -> value)."""
        return {p.name: p.suggest(trial) for p in self.parameters}

    def to_dict(self) -> dict[str, Any]:
        """The space as YAML-ready data (what :func:`parse_space` reads)."""
        entries: dict[str, Any] = {}
        for p in self.parameters:
            entry: dict[str, Any] = {}
            if p.distribution == "categorical":
                entry["categorical"] = list(p.arguments["choices"])
            else:
                entry[p.distribution] = dict(p.arguments)
            entry["to"] = p.target
            if p.transform is not None:
                entry["transform"] = p.transform
            if p.values is not None:
                entry["values"] = copy.deepcopy(dict(p.values))
            entries[p.name] = entry
        return entries


def to_hyperparams(
    space: SearchSpace, params: Mapping[str, Any]
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Convert a trial's parameters to ``(hyperparameters, scenario changes)``.

    ``params`` may hold names the space does not know (e.g. a study's extra parameters);
    they are ignored. Parameters of the space missing from ``params`` stay unset.

    :param space: the space the parameters were sampled from.
    :param params: the tuner's parameter values (``trial.params``).
    """
    hyperparams: dict[str, Any] = {}
    scenario: dict[str, Any] = {}
    for parameter in space.parameters:
        if parameter.name not in params:
            continue
        value = parameter.convert(params[parameter.name])
        if parameter.target.startswith(SCENARIO_PREFIX):
            scenario[parameter.target[len(SCENARIO_PREFIX) :]] = value
        else:
            set_path(hyperparams, parameter.target, value)
    return hyperparams, scenario


def space_path(algo: str) -> Path:
    """The YAML file of ``algo``'s search space (``tuning/spaces/<algo>.yaml``)."""
    return Path(str(resources.files("sb3_uav.tuning").joinpath(f"spaces/{algo}.yaml")))


def load_space(algo: str, path: str | Path | None = None) -> SearchSpace:
    """The search space of learner ``algo``: from ``path`` if given, else its own file.

    :param algo: a registered learner (``sb3_uav.learners.registry.LEARNERS``) or ``"pareto"``.
    :param path: a search-space YAML replacing the learner's.
    """
    if algo != "pareto":
        get_learner(algo)
    path = Path(path) if path is not None else space_path(algo)
    if not path.exists():
        raise ValueError(
            f"no search space for {algo!r}: {path} does not exist (write one in the format of "
            f"{space_path('ddpg')})"
        )
    return parse_space(read_yaml_mapping(path, "search space"), name=str(path))


def parse_space(data: Any, name: str = "<search space>") -> SearchSpace:
    """Validate search-space data (a mapping, as in the YAML files) into a SearchSpace.

    :param data: parameter name -> entry.
    :param name: where the data came from, for messages.
    """
    if not isinstance(data, Mapping) or not data:
        raise ValueError(f"search space {name} must be a non-empty mapping of parameters")
    parameters = []
    targets: set[str] = set()
    for key, entry in data.items():
        if not isinstance(key, str):
            # YAML reads `1:` as an int and `on:` as true; Optuna and --enqueue name
            # parameters by text, so str(key) would not be what the user wrote.
            raise ValueError(
                f"search space {name}: parameter name {key!r} ({type(key).__name__}) is not "
                f"text: quote it ('{key}')"
            )
        parameter = _parse_parameter(key, entry, name)
        if parameter.target in targets:
            raise ValueError(f"search space {name}: two parameters set {parameter.target!r}")
        targets.add(parameter.target)
        parameters.append(parameter)
    return SearchSpace(name, tuple(parameters))


def _parse_parameter(key: str, entry: Any, name: str) -> Parameter:
    where = f"search space {name}, parameter {key!r}"
    if not isinstance(entry, Mapping):
        raise ValueError(f"{where}: must be a mapping, got {entry!r}")
    unknown = sorted(map(str, set(entry) - _ENTRY_KEYS))
    if unknown:
        raise ValueError(f"{where}: unknown keys {unknown}; allowed {sorted(_ENTRY_KEYS)}")
    kinds = [kind for kind in DISTRIBUTIONS if kind in entry]
    if len(kinds) != 1:
        raise ValueError(f"{where}: needs exactly one of {list(DISTRIBUTIONS)}, got {kinds}")
    kind = kinds[0]
    target = entry.get("to")
    if not isinstance(target, str) or not target or any(not part for part in target.split(".")):
        raise ValueError(f"{where}: 'to' must be a dotted path such as 'policy_kwargs.net_arch'")
    transform = entry.get("transform")
    if transform is not None and (not isinstance(transform, str) or transform not in TRANSFORMS):
        raise ValueError(
            f"{where}: transform must be one of {sorted(TRANSFORMS)}, got {transform!r}"
        )
    values = entry.get("values")
    if kind == "categorical":
        choices = entry["categorical"]
        if not isinstance(choices, list) or not choices:
            raise ValueError(f"{where}: categorical must be a non-empty list of choices")
        for choice in choices:
            # Optuna stores categorical choices as these types only.
            if choice is not None and not isinstance(choice, bool | int | float | str):
                raise ValueError(
                    f"{where}: choice {choice!r} must be None, bool, int, float or str; name "
                    "structured values and map the names through 'values'"
                )
        if values is not None:
            if not isinstance(values, Mapping) or set(values) != set(choices):
                raise ValueError(f"{where}: 'values' must map exactly the choices {choices}")
        arguments: dict[str, Any] = {"choices": tuple(choices)}
    else:
        if values is not None:
            raise ValueError(f"{where}: 'values' is for categorical parameters only")
        arguments = _range_arguments(kind, entry[kind], where)
    return Parameter(key, kind, arguments, target, transform, values)


def _range_arguments(kind: str, spec: Any, where: str) -> dict[str, Any]:
    allowed = _FLOAT_KEYS if kind == "float" else _INT_KEYS
    if not isinstance(spec, Mapping) or not {"low", "high"} <= set(spec) <= allowed:
        raise ValueError(f"{where}: {kind} needs {{low, high}} and optionally {{log, step}}")
    number = float if kind == "float" else int
    arguments: dict[str, Any] = {}
    for bound in ("low", "high"):
        value = spec[bound]
        valid = isinstance(value, int | float) and not isinstance(value, bool)
        if kind == "int":
            valid = valid and float(value).is_integer()
        if not valid or not math.isfinite(value):
            raise ValueError(f"{where}: {bound} must be a finite {kind}, got {value!r}")
        arguments[bound] = number(value)
    if arguments["low"] > arguments["high"]:
        raise ValueError(f"{where}: low {arguments['low']} > high {arguments['high']}")
    log = spec.get("log", False)
    if not isinstance(log, bool):
        raise ValueError(f"{where}: log must be true or false, got {log!r}")
    if log and arguments["low"] <= 0:
        raise ValueError(f"{where}: a log range needs low > 0, got {arguments['low']}")
    arguments["log"] = log
    if "step" in spec:
        if log:
            raise ValueError(f"{where}: step and log cannot be combined")
        step = spec["step"]
        valid = isinstance(step, int | float) and not isinstance(step, bool)
        if kind == "int":
            valid = valid and float(step).is_integer()
        if not valid or not math.isfinite(step) or step <= 0:
            raise ValueError(f"{where}: step must be a finite {kind} > 0, got {step!r}")
        arguments["step"] = number(step)
    return arguments


def has_path(mapping: Mapping[str, Any], path: str) -> bool:
    """Whether the nested ``mapping`` fixes the dotted ``path``: it sets the path itself, or a
    key above it to a value that is not a mapping (``action_noise: null`` fixes
    ``action_noise.sigma``)."""
    node: Any = mapping
    for part in path.split("."):
        if not isinstance(node, Mapping):
            return True
        if part not in node:
            return False
        node = node[part]
    return True


def set_path(mapping: dict[str, Any], path: str, value: Any) -> None:
    """Set the dotted ``path`` of the nested ``mapping`` to ``value``, creating mappings. A
    mapping ``value`` at a path that holds one already is merged into it, so parameters that
    set a section (``imitation``) and parameters that set keys inside it (``imitation.episodes``)
    give the same result in any order."""
    *parents, last = path.split(".")
    node = mapping
    for part in parents:
        node = node.setdefault(part, {})
        if not isinstance(node, dict):
            raise ValueError(f"cannot set {path!r}: {part!r} is not a mapping")
    if isinstance(value, dict) and isinstance(node.get(last), dict):
        node[last] = {**node[last], **value}
    else:
        node[last] = value


def param_sampler(algo: str, path: str | Path | None = None) -> Callable[..., dict[str, Any]]:
    """The sampler of learner ``algo``: ``trial -> the tuner's parameters`` (zoo-style
    ``sample_<algo>_params``), reading its space from ``path`` or ``tuning/spaces/<algo>.yaml``.

    :param algo: a registered learner.
    :param path: a search-space YAML replacing the learner's.
    """
    return load_space(algo, path).sample
