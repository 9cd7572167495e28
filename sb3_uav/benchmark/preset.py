"""Benchmark presets: what a benchmark runs, read from ``benchmark_presets.yaml`` or a file.

A preset (:class:`BenchmarkPreset`) lists the learners, heuristics, lambdas (``aoi_weight``)
and seeds, and gives the training budget in **env steps**, equal for every learner; each
(method, lambda, seed) is one :class:`Job`. :func:`load_preset` reads a built-in preset or a
YAML file (``base: NAME`` starts it from a built-in one), and :func:`override_preset` changes
a few of its values the way the command-line flags do (:data:`OVERRIDE_FLAGS`), recording in
the preset what was overridden.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import numbers
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import yaml
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm

from sb3_uav.baselines.heuristics import HEURISTICS
from sb3_uav.benchmark.trained import check_models, file_digest, model_file
from sb3_uav.cli_args import VALIDATION_EVAL_SEED
from sb3_uav.envs.config import UAVAoIConfig
from sb3_uav.envs.validation import describe
from sb3_uav.evaluation import check_training_seed
from sb3_uav.files import read_yaml_mapping
from sb3_uav.learners.registry import LEARNERS, default_hyperparams, get_learner, merge_hyperparams

__all__ = [
    "OVERRIDE_FLAGS",
    "PRESETS_RESOURCE",
    "BenchmarkError",
    "BenchmarkPreset",
    "Job",
    "builtin_presets",
    "load_preset",
    "override_preset",
]

PRESETS_RESOURCE = "hyperparams/benchmark_presets.yaml"
"""The built-in presets, inside the sb3_uav package."""

OVERRIDE_FLAGS = {
    "episodes": "--episodes",
    "seeds": "--seeds",
    "aoi_weights": "--aoi-weights",
    "curve_aoi_weight": "--aoi-weights",
    "learners": "--learners",
    "heuristics": "--heuristics",
    "n_envs": "--n-envs",
    "curve_every_env_steps": "--curve-every",
    "small_budget": "--episodes",
    "scenario": "--config",
}
"""The keys of ``BenchmarkPreset.overrides`` and the command-line flag that sets each:
``curve_aoi_weight`` follows ``--aoi-weights`` when the preset's Fig. 3 lambda is not among
them, ``small_budget`` becomes true when ``--episodes`` lowers a full budget."""


class BenchmarkError(ValueError):
    """A preset or an output folder the benchmark cannot use (the message says why)."""


@dataclass(frozen=True)
class BenchmarkPreset:
    """What a benchmark runs (one entry of ``benchmark_presets.yaml``).

    :param name: the preset's name.
    :param description: what it is for, printed at the start.
    :param small_budget: True for a budget far below the paper's (said in the output).
    :param learners: learners trained (``sb3_uav.learners.registry.LEARNERS``).
    :param heuristics: baselines evaluated (``sb3_uav.baselines.heuristics.HEURISTICS``).
    :param aoi_weights: the lambda grid, each in [0, 1].
    :param seeds: training seeds (the random heuristic's seed too).
    :param env_steps: training budget of every learner run, in env steps.
    :param n_envs: env copies per training run.
    :param learning_starts_env_steps: random warm-up in env steps (None: learner default).
    :param eval_episodes: held-out layouts of the final evaluation, the same for all methods.
    :param eval_seed: seed of the scoring final evaluation (0: test layouts; curves: validation).
    :param curve_every_env_steps: env steps between learning-curve evaluations (0: none).
    :param curve_episodes: held-out layouts per learning-curve evaluation.
    :param curve_aoi_weight: the lambda of the learning-curve figure (Fig. 3).
    :param checkpoint_every_env_steps: env steps between mid-run checkpoints (0: none).
    :param tensorboard: write TensorBoard logs to ``OUT/tensorboard``.
    :param scenario: UAVAoIConfig fields changed from the defaults (not ``aoi_weight``).
    :param hyperparams: changes to the learners' defaults: ``common``, then per learner.
    :param models: trained models evaluated as methods of their own, not trained here: method
        name -> path template with ``{aoi_weight}`` and ``{seed}``
        (:mod:`sb3_uav.benchmark.trained`).
    :param overrides: what :func:`override_preset` changed (the command-line flags): key ->
        ``{"value": given, "preset": the preset's own value}``, keys of ``OVERRIDE_FLAGS``
        (``episodes`` stands for ``env_steps``); empty for a preset used as written.
    """

    name: str
    description: str
    small_budget: bool
    learners: tuple[str, ...]
    heuristics: tuple[str, ...]
    aoi_weights: tuple[float, ...]
    seeds: tuple[int, ...]
    env_steps: int
    n_envs: int
    learning_starts_env_steps: int | None
    eval_episodes: int
    eval_seed: int
    curve_every_env_steps: int
    curve_episodes: int
    curve_aoi_weight: float
    checkpoint_every_env_steps: int
    tensorboard: bool
    scenario: dict[str, Any] = field(default_factory=dict)
    hyperparams: dict[str, dict[str, Any]] = field(default_factory=dict)
    models: dict[str, str] = field(default_factory=dict)
    overrides: dict[str, dict[str, Any]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        where = f"preset {self.name!r}"
        if not isinstance(self.description, str):
            raise BenchmarkError(f"{where}: description must be a string")
        for key in ("small_budget", "tensorboard"):
            if not isinstance(getattr(self, key), bool):
                raise BenchmarkError(f"{where}: {key} must be true or false")
        # The element types first: the checks below hash the elements (set, ``in``).
        for key, expected in _LIST_FIELDS.items():
            values = getattr(self, key)
            if not isinstance(values, tuple):
                raise BenchmarkError(
                    f"{where}: {key} must be a list of {expected}, got {describe(values)}"
                )
            wrong = [value for value in values if not _ELEMENT_CHECKS[key](value)]
            if wrong:
                raise BenchmarkError(
                    f"{where}: {key} must be a list of {expected}, got {describe(wrong[0])} in it"
                )
        for key, known in (("learners", LEARNERS), ("heuristics", HEURISTICS)):
            values = getattr(self, key)
            unknown = [value for value in values if value not in known]
            if unknown:
                raise BenchmarkError(
                    f"{where}: unknown {key} {unknown}; choose from {sorted(known)}"
                )
            if len(set(values)) != len(values):
                raise BenchmarkError(f"{where}: {key} lists a method twice: {list(values)}")
        try:
            check_models(where, self.models, {*LEARNERS, *HEURISTICS})
        except ValueError as error:
            raise BenchmarkError(str(error)) from None
        if not self.learners and not self.heuristics and not self.models:
            raise BenchmarkError(f"{where}: no learner, heuristic or model to run")
        if not self.aoi_weights or len(set(self.aoi_weights)) != len(self.aoi_weights):
            raise BenchmarkError(f"{where}: aoi_weights must be distinct values, at least one")
        for value in self.aoi_weights:
            if not 0.0 <= value <= 1.0:
                raise BenchmarkError(f"{where}: every aoi_weight must be in [0, 1], got {value}")
        curve = self.curve_aoi_weight
        if not isinstance(curve, float) or not 0.0 <= curve <= 1.0:
            raise BenchmarkError(
                f"{where}: curve_aoi_weight must be a number in [0, 1], got {describe(curve)}"
            )
        if not self.seeds or len(set(self.seeds)) != len(self.seeds):
            raise BenchmarkError(f"{where}: seeds must be distinct integers, at least one")
        try:
            for seed in self.seeds:
                check_training_seed(seed)
        except ValueError as error:
            raise BenchmarkError(f"{where}: {error}") from None
        for key, (low, high) in _INT_BOUNDS.items():
            _check_int(where, key, getattr(self, key), low, high)
        if self.learning_starts_env_steps is not None:
            _check_int(where, "learning_starts_env_steps", self.learning_starts_env_steps, 0)
        if (
            not isinstance(self.scenario, dict)
            or "aoi_weight" in self.scenario
            or not all(isinstance(key, str) for key in self.scenario)
        ):
            raise BenchmarkError(
                f"{where}: scenario must be a mapping of UAVAoIConfig fields without "
                f"aoi_weight (the lambdas come from aoi_weights), got {describe(self.scenario)}"
            )
        try:
            UAVAoIConfig.from_dict(self.scenario)
        except (TypeError, ValueError) as error:
            raise BenchmarkError(f"{where}: scenario: {error}") from None
        allowed = {"common", *LEARNERS}
        if not isinstance(self.hyperparams, dict) or not set(self.hyperparams) <= allowed:
            given = (
                f"keys {sorted(self.hyperparams, key=str)}"
                if isinstance(self.hyperparams, dict)
                else describe(self.hyperparams)
            )
            raise BenchmarkError(
                f"{where}: hyperparams must map 'common' or learner names to SB3 kwargs, "
                f"got {given}"
            )
        for key, learner_kwargs in self.hyperparams.items():
            if not isinstance(learner_kwargs, dict):
                raise BenchmarkError(f"{where}: hyperparams.{key} must be a mapping")
        if not isinstance(self.overrides, dict) or not all(
            key in OVERRIDE_FLAGS and isinstance(value, dict) and set(value) == {"value", "preset"}
            for key, value in self.overrides.items()
        ):
            raise BenchmarkError(
                f"{where}: overrides must map keys of {sorted(OVERRIDE_FLAGS)} to "
                "{value: ..., preset: ...} (it is written by the engine)"
            )

    @classmethod
    def from_dict(cls, name: str, values: dict[str, Any]) -> BenchmarkPreset:
        """Build a preset from YAML data; unknown or missing keys raise BenchmarkError.

        :param name: the preset's name.
        :param values: its keys (those of ``BenchmarkPreset`` but ``name``).
        """
        if not isinstance(values, dict):
            raise BenchmarkError(f"preset {name!r} must be a mapping, got {type(values).__name__}")
        keys = [f for f in cls.__dataclass_fields__ if f != "name"]
        # key=str: YAML keys may be numbers too (``1: x``), which do not sort with strings.
        unknown = sorted(set(values) - set(keys), key=str)
        optional = ("scenario", "hyperparams", "models", "overrides")
        missing = [key for key in keys if key not in values and key not in optional]
        if unknown or missing:
            raise BenchmarkError(
                f"preset {name!r}: unknown keys {unknown}, missing keys {missing}; a preset "
                f"has the keys {keys}"
            )
        values = copy.deepcopy(values)
        for key, expected in _LIST_FIELDS.items():
            # A YAML list, or null for none: a string or a mapping would be taken apart into
            # its characters or keys, a number not at all.
            if values[key] is not None and not isinstance(values[key], list):
                raise BenchmarkError(
                    f"preset {name!r}: {key} must be a list of {expected}, got "
                    f"{describe(values[key])}"
                )
            values[key] = tuple(values[key] or ())
        values["aoi_weights"] = tuple(_as_float(v) for v in values["aoi_weights"])
        values["curve_aoi_weight"] = _as_float(values["curve_aoi_weight"])
        for key in ("scenario", "hyperparams", "models", "overrides"):
            # Left out or null: none; any other value (``0``, ``""``) is checked as it is.
            values[key] = {} if values.get(key) is None else values[key]
        return cls(name=name, **values)

    def to_dict(self) -> dict[str, Any]:
        """The preset as YAML-friendly data (``from_dict(name, to_dict())`` rebuilds it)."""
        values = asdict(self)
        values.pop("name")
        for key in ("learners", "heuristics", "aoi_weights", "seeds"):
            values[key] = list(values[key])
        return values

    @property
    def base_config(self) -> UAVAoIConfig:
        """The scenario at the default lambda."""
        return UAVAoIConfig.from_dict(self.scenario)

    def config(self, aoi_weight: float) -> UAVAoIConfig:
        """The scenario at ``aoi_weight``."""
        return self.base_config.replace(aoi_weight=float(aoi_weight))

    def timesteps_per_env_step(self, method: str) -> int:
        """SB3 timesteps per env step: N for a per-agent learner, 1 centralized, 0 heuristic
        (and 0 for a trained model of ``models``, whose training is not the benchmark's)."""
        if method in self.heuristics or method in self.models:
            return 0
        from sb3_uav.learners.registry import slots_per_env

        return slots_per_env(get_learner(method), self.base_config)

    def learner_hyperparams(self, method: str) -> dict[str, Any]:
        """The changes to ``method``'s defaults: ``common``, the learner's own, the warm-up.
        ``common`` and the warm-up are the off-policy learners' (replay, action noise): an
        on-policy learner (ippo, mappo) takes only its own section."""
        if issubclass(get_learner(method).algorithm, OnPolicyAlgorithm):
            return merge_hyperparams({}, self.hyperparams.get(method, {}))
        changes = merge_hyperparams(
            self.hyperparams.get("common", {}), self.hyperparams.get(method, {})
        )
        if self.learning_starts_env_steps is not None:
            changes["learning_starts"] = (
                self.learning_starts_env_steps * self.timesteps_per_env_step(method)
            )
        return changes

    @property
    def methods(self) -> tuple[str, ...]:
        """Every method, in the order of the outputs: learners, trained models, heuristics."""
        return (*self.learners, *self.models, *self.heuristics)

    def jobs(self) -> list[Job]:
        """Every run of the preset: learners, then trained models (``"model"``: evaluated
        only), then heuristics, each over lambdas and seeds."""
        kinds = {
            **dict.fromkeys(self.learners, "learner"),
            **dict.fromkeys(self.models, "model"),
            **dict.fromkeys(self.heuristics, "heuristic"),
        }
        return [
            Job(method, kinds[method], weight, seed)
            for method in self.methods
            for weight in self.aoi_weights
            for seed in self.seeds
        ]

    def model_file(self, job: Job) -> Path:
        """The file of a ``"model"`` job: its template at the job's lambda and seed."""
        return model_file(self.models[job.method], job.aoi_weight, job.seed)

    def settings(self, job: Job) -> dict[str, Any]:
        """What determines ``job``'s result; a finished run made with other settings is not
        reused (see :func:`run_benchmark`)."""
        settings: dict[str, Any] = {
            "kind": job.kind,
            "scenario": self.config(job.aoi_weight).to_dict(),
            "eval_episodes": self.eval_episodes,
            "eval_seed": self.eval_seed,
        }
        if job.kind == "model":
            path = self.model_file(job)
            settings["model"] = {"path": str(path), "sha256": file_digest(path)}
        if job.kind == "learner":
            settings.update(
                env_steps=self.env_steps,
                timesteps=self.env_steps * self.timesteps_per_env_step(job.method),
                n_envs=self.n_envs,
                hyperparams=merge_hyperparams(
                    default_hyperparams(job.method), self.learner_hyperparams(job.method)
                ),
                curve_every_env_steps=self.curve_every_env_steps,
                curve_episodes=self.curve_episodes,
                curve_eval_seed=VALIDATION_EVAL_SEED,
            )
        # The JSON round trip makes tuples lists, as a run file read back has them.
        return json.loads(json.dumps(settings))

    def budget_line(self) -> str:
        """One line on the training budget in env steps and timesteps, and what the
        command line overrode (:meth:`override_text`)."""
        config = self.base_config
        episodes = self.env_steps / config.episode_length
        line = (
            f"{self.env_steps:,} env steps ({episodes:,.0f} episodes of {config.episode_length}) "
            f"per learner run = {self.env_steps * config.num_uavs:,} SB3 timesteps for the "
            f"per-agent learners (x N = {config.num_uavs}), {self.env_steps:,} for maddpg/matd3"
        )
        overridden = self.override_text()
        return f"{line}; {overridden}" if overridden else line

    def override_text(self) -> str:
        """What the command line changed, e.g. ``overridden: --episodes 2,000 (preset paper:
        50,000), --seeds 0 1 (preset paper: 0 1 2)``; empty without overrides."""
        if not self.overrides:
            return ""
        parts = []
        for key in OVERRIDE_FLAGS:
            if key not in self.overrides or key == "small_budget":
                continue
            given, original = (_override_value(self.overrides[key][k]) for k in ("value", "preset"))
            if key == "episodes" and "small_budget" in self.overrides:
                parts.append(f"--episodes {given} (preset {self.name}: {original}; small budget)")
            elif key == "scenario":
                # The fields whose value the --config file changed, not both whole mappings.
                value, before = self.overrides[key]["value"], self.overrides[key]["preset"]
                defaults = UAVAoIConfig().to_dict()
                changed = [
                    f"{name}={_override_value(value[name])}"
                    for name in value
                    if value[name] != before.get(name, defaults.get(name))
                ]
                parts.append(f"--config {' '.join(changed) or '(no change)'}")
            elif key == "curve_aoi_weight":
                parts.append(
                    f"Fig. 3 at λ = {given} (preset {self.name}: {original}, not among "
                    "--aoi-weights)"
                )
            else:
                parts.append(f"{OVERRIDE_FLAGS[key]} {given} (preset {self.name}: {original})")
        return "overridden: " + ", ".join(parts)


@dataclass(frozen=True)
class Job:
    """One run: a method at one lambda and seed.

    :param method: learner or heuristic name.
    :param kind: ``"learner"``, ``"model"`` (a trained model, evaluated only) or
        ``"heuristic"``.
    :param aoi_weight: lambda.
    :param seed: training seed (the random heuristic's policy seed).
    """

    method: str
    kind: str
    aoi_weight: float
    seed: int

    @property
    def name(self) -> str:
        return f"{self.method}_lam{self.aoi_weight:g}_seed{self.seed}"


def builtin_presets() -> dict[str, dict[str, Any]]:
    """The built-in presets as data (``benchmark_presets.yaml``)."""
    text = resources.files("sb3_uav").joinpath(PRESETS_RESOURCE).read_text(encoding="utf-8")
    return yaml.safe_load(text)


def load_preset(name_or_path: str | Path) -> BenchmarkPreset:
    """A built-in preset by name, or one read from a YAML file.

    A file holds one preset mapping; with ``base: NAME`` it starts from the built-in preset
    NAME and each key it gives replaces that preset's value. The preset is named by its
    ``name`` key if it has one (the record ``OUT/preset.yaml`` of a benchmark does, so a
    finished benchmark's record reruns as it is), else by the file's stem.

    :param name_or_path: ``"quick"``, ``"paper"`` or a path to a ``.yaml`` file.
    """
    presets = builtin_presets()
    if str(name_or_path) in presets:
        return BenchmarkPreset.from_dict(str(name_or_path), presets[str(name_or_path)])
    path = Path(name_or_path)
    if not path.is_file():
        raise BenchmarkError(
            f"unknown preset {str(name_or_path)!r}: give a built-in preset "
            f"({', '.join(sorted(presets))}) or the path of a preset YAML file"
        )
    try:
        values = read_yaml_mapping(path, "preset file")
    except ValueError as error:
        raise BenchmarkError(str(error)) from None
    name = values.pop("name", path.stem)
    if not isinstance(name, str) or not name:
        raise BenchmarkError(f"preset file {str(path)!r}: name must be a non-empty string")
    base = values.pop("base", None)
    if base is not None:
        if not isinstance(base, str) or base not in presets:
            raise BenchmarkError(
                f"preset file {str(path)!r}: base {base!r} is not a built-in preset "
                f"({', '.join(sorted(presets))})"
            )
        values = {**presets[base], **values}
    return BenchmarkPreset.from_dict(name, values)


def override_preset(
    preset: BenchmarkPreset,
    *,
    episodes: int | None = None,
    seeds: Sequence[int] | None = None,
    aoi_weights: Sequence[float] | None = None,
    learners: Sequence[str] | None = None,
    heuristics: Sequence[str] | None = None,
    n_envs: int | None = None,
    curve_every: int | None = None,
    scenario: dict[str, Any] | None = None,
) -> BenchmarkPreset:
    """``preset`` with the values the command line gives (``None``: keep the preset's).

    Each value is checked like the preset's own (a bad one raises BenchmarkError naming its
    flag), and every value that differs from the preset's is recorded in ``overrides`` with
    the preset's own value, so ``OUT/preset.yaml`` and the budget line say what was changed.
    When the preset's Fig. 3 lambda (``curve_aoi_weight``) is not among ``aoi_weights``, the
    closest of them (the smaller on a tie) takes its place, recorded the same way.

    :param preset: the preset to change.
    :param episodes: training episodes per learner run: ``env_steps = episodes x T`` (the
        scenario's ``episode_length``).
    :param seeds: the training seeds.
    :param aoi_weights: the lambda grid.
    :param learners: the learners trained (empty: none).
    :param heuristics: the heuristics evaluated (empty: none).
    :param n_envs: env copies per training run.
    :param curve_every: env steps between learning-curve evaluations (0: none).
    :param scenario: UAVAoIConfig fields (``--config``, e.g. ``scenario_values("authors-code")``)
        that replace the preset's own scenario values; the preset's other scenario values
        (its ``reward_mode``) stay. ``aoi_weight`` is refused: the lambdas are the grid's.
    """
    changes: dict[str, Any] = {}
    recorded: dict[str, tuple[Any, Any]] = {}
    if scenario is not None:
        if not isinstance(scenario, dict) or "aoi_weight" in scenario:
            raise BenchmarkError(
                "--config: a benchmark's scenario sets no aoi_weight (the lambdas come from the "
                "preset's aoi_weights or --aoi-weights)"
            )
        changes["scenario"] = {**preset.scenario, **scenario}
        recorded["scenario"] = (changes["scenario"], preset.scenario)
    if episodes is not None:
        _check_int("--episodes", "the number of episodes", episodes, 1)
        # The episode length of the scenario the runs will use.
        length = UAVAoIConfig.from_dict(changes.get("scenario", preset.scenario)).episode_length
        changes["env_steps"] = episodes * length
        per_run = preset.env_steps / length
        recorded["episodes"] = (episodes, int(per_run) if per_run.is_integer() else per_run)
        if changes["env_steps"] < preset.env_steps and not preset.small_budget:
            changes["small_budget"] = True
            recorded["small_budget"] = (True, False)
    given = {
        "seeds": None if seeds is None else tuple(seeds),
        "aoi_weights": None if aoi_weights is None else tuple(_as_float(w) for w in aoi_weights),
        "learners": None if learners is None else tuple(learners),
        "heuristics": None if heuristics is None else tuple(heuristics),
        "n_envs": n_envs,
        "curve_every_env_steps": curve_every,
    }
    for key, value in given.items():
        if value is not None:
            changes[key] = value
            recorded[key] = (value, getattr(preset, key))
    weights = changes.get("aoi_weights")
    if weights and all(isinstance(w, float) for w in weights):
        if not any(abs(w - preset.curve_aoi_weight) <= 1e-9 for w in weights):
            closest = min(weights, key=lambda w: (abs(w - preset.curve_aoi_weight), w))
            changes["curve_aoi_weight"] = closest
            recorded["curve_aoi_weight"] = (closest, preset.curve_aoi_weight)
    try:
        result = dataclasses.replace(preset, **changes)
    except BenchmarkError as error:
        # Name the flag: the first change the preset refuses on its own, else (a combination,
        # e.g. no learner and no heuristic) every flag given.
        for key, value in changes.items():
            try:
                dataclasses.replace(preset, **{key: value})
            except BenchmarkError as alone:
                raise BenchmarkError(f"{_flag(key)}: {alone}") from None
        flags = ", ".join(dict.fromkeys(_flag(key) for key in changes))
        raise BenchmarkError(f"{flags}: {error}") from None
    overrides = copy.deepcopy(preset.overrides)
    for key, (value, original) in recorded.items():
        if _plain(value) == _plain(original):
            continue
        # A preset overridden twice keeps the value of the preset as written.
        first = overrides.get(key, {}).get("preset", original)
        overrides[key] = {"value": _plain(value), "preset": _plain(first)}
    return dataclasses.replace(result, overrides=overrides)


_LIST_FIELDS = {
    "learners": "learner names",
    "heuristics": "heuristic names",
    "aoi_weights": "numbers in [0, 1]",
    "seeds": "integers >= 0",
}
"""The preset keys that hold a list, and what each element must be (for the messages)."""

_ELEMENT_CHECKS = {
    "learners": lambda value: isinstance(value, str),
    "heuristics": lambda value: isinstance(value, str),
    # Ints are floats by now (``_as_float``); a bool, a string or a list is not.
    "aoi_weights": lambda value: isinstance(value, float) and math.isfinite(value),
    "seeds": lambda value: isinstance(value, numbers.Integral) and not isinstance(value, bool),
}


_INT_BOUNDS: dict[str, tuple[int, int | None]] = {
    "env_steps": (1, 10**9), "n_envs": (1, 1024), "eval_episodes": (1, 10**5),
    "eval_seed": (0, None), "curve_every_env_steps": (0, None), "curve_episodes": (1, 10**5),
    "checkpoint_every_env_steps": (0, None),
}  # fmt: skip
"""The integer keys of a preset, each (lowest, highest or None). The highest refuse a typo that
would run for ever or fill the memory: 800 times the paper's budget, 32 times its copies."""


def _check_int(where: str, key: str, value: Any, low: int, high: int | None = None) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise BenchmarkError(f"{where}: {key} must be an integer >= {low}, got {value!r}")
    if high is not None and value > high:
        raise BenchmarkError(f"{where}: {key} must be at most {high:,}, got {value:,}")


def _as_float(value: Any) -> Any:
    # YAML reads 0 and 1 as ints; a lambda is a float either way.
    return float(value) if isinstance(value, int) and not isinstance(value, bool) else value


def _flag(key: str) -> str:
    """The command-line flag behind a changed preset key (``env_steps``: ``--episodes``)."""
    return OVERRIDE_FLAGS.get(key, "--episodes")


def _plain(value: Any) -> Any:
    """A YAML/JSON-friendly copy (tuples become lists)."""
    return json.loads(json.dumps(value))


def _override_value(value: Any) -> str:
    if isinstance(value, list):
        return " ".join(_override_value(item) for item in value) if value else "(none)"
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, int) and not isinstance(value, bool):
        return f"{value:,}"
    return str(value)
