"""``sb3-uav benchmark``: train every learner over a lambda grid and seeds, evaluate every
method on the same held-out layouts, and write the paper's Fig. 3 / Fig. 4 and a table.

::

    sb3-uav benchmark --preset quick --out results/ --jobs 2
    sb3-uav benchmark --preset paper --out results/ --jobs 32
    sb3-uav benchmark --preset my_preset.yaml --out results/    # base: quick + changes
    sb3-uav benchmark --replot --out results/                   # redraw from the tables

A preset (``sb3_uav/hyperparams/benchmark_presets.yaml``) lists the learners, heuristics,
lambdas (``aoi_weight``) and seeds, and gives the training budget in **env steps**, equal
for every learner: the engine converts it to SB3 timesteps, x N for the per-agent learners
(one timestep per agent transition) and x 1 for the centralized MADDPG/MATD3 (one per joint
transition); ``results.csv`` reports both.

Every (method, lambda, seed) is one independent run. A finished run writes
``OUT/runs/<method>_lam<lambda>_seed<seed>.json`` (e.g. ``cadtc_lam0.5_seed0.json``) and is
never redone, so a crashed or interrupted benchmark resumes where it stopped (a learner with
mid-run checkpoints resumes from its newest one); ``--jobs K`` runs K at once in separate
processes, each on one torch thread. Learners are trained with
:func:`sb3_uav.training.train`, whose held-out evaluation hook gives the learning-curve
points; then every final model and every heuristic is evaluated with
:func:`sb3_uav.evaluation.evaluate_policy` on the same ``eval_episodes`` layouts (evaluation
seed ``eval_seed``).

Outputs in ``OUT``: ``results.csv`` (one row per method x lambda x seed: means, 95% CI
half-widths over the layouts, budget, wall time), ``episodes.csv`` (every evaluated layout),
``curves.csv`` (learning-curve points), ``fig3_learning_curves.png``, ``fig4_pareto.png``,
``hypervolume.png``, ``table.md`` (per method and lambda, aggregated over seeds; see
:func:`sb3_uav.plots.aggregate`), ``preset.yaml`` (the resolved preset) and ``summary.json``
(wall time and counts of every call that ran runs). ``--replot`` rebuilds the figures and
the table from ``results.csv``, ``episodes.csv``, ``curves.csv`` and ``preset.yaml`` (plus
``summary.json`` for the wall-time line, where present).
"""

from __future__ import annotations

import argparse
import copy
import csv
import json
import math
import multiprocessing
import os
import shutil
import time
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import yaml
from tqdm import tqdm

from envs.config import UAVAoIConfig
from sb3_uav import plots
from sb3_uav.evaluation import METRICS, check_training_seed, evaluate_policy
from sb3_uav.heuristics import HEURISTICS, make_heuristic
from sb3_uav.learners import LEARNERS, default_hyperparams, get_learner, merge_hyperparams

PRESETS_RESOURCE = "hyperparams/benchmark_presets.yaml"
"""The built-in presets, inside the sb3_uav package."""

RESULT_COLUMNS = (
    "method",
    "kind",
    "aoi_weight",
    "seed",
    "env_steps",
    "timesteps",
    "timesteps_per_env_step",
    "episodes_trained",
    "eval_episodes",
    *(name for metric in METRICS for name in (metric, f"{metric}_ci95")),
    "train_seconds",
    "train_cpu_seconds",
    "eval_seconds",
    "wall_seconds",
)
CURVE_COLUMNS = (
    "method",
    "aoi_weight",
    "seed",
    "timesteps",
    "env_steps",
    "episodes",
    "cpu_seconds",
    *(name for metric in METRICS for name in (metric, f"{metric}_ci95")),
    "power_w",
    "power_w_ci95",
)
EPISODE_COLUMNS = ("method", "aoi_weight", "seed", "episode", *METRICS)

# Seconds per run of the quick preset, measured on the idle 2-core machine: only used to
# start the longest runs first, which shortens the total wall time with several jobs.
_RELATIVE_COST = {
    "cadtc": 95,
    "cadtc-nosc": 94,
    "matd3": 83,
    "maddpg": 77,
    "td3": 32,
    "ddpg": 30,
}


class BenchmarkError(ValueError):
    """A preset or an output folder the benchmark cannot use (the message says why)."""


@dataclass(frozen=True)
class BenchmarkPreset:
    """What a benchmark runs (one entry of ``benchmark_presets.yaml``).

    :param name: the preset's name.
    :param description: what it is for, printed at the start.
    :param small_budget: True for a budget far below the paper's (said in the output).
    :param learners: learners trained (``sb3_uav.learners.LEARNERS``).
    :param heuristics: baselines evaluated (``sb3_uav.heuristics.HEURISTICS``).
    :param aoi_weights: the lambda grid, each in [0, 1].
    :param seeds: training seeds (the random heuristic's seed too).
    :param env_steps: training budget of every learner run, in env steps.
    :param n_envs: env copies per training run.
    :param learning_starts_env_steps: random warm-up in env steps (None: learner default).
    :param eval_episodes: held-out layouts of the final evaluation, the same for all methods.
    :param eval_seed: evaluation seed (layouts from ``EVAL_SEED_OFFSET + eval_seed``).
    :param curve_every_env_steps: env steps between learning-curve evaluations (0: none).
    :param curve_episodes: held-out layouts per learning-curve evaluation.
    :param curve_aoi_weight: the lambda of the learning-curve figure (Fig. 3).
    :param checkpoint_every_env_steps: env steps between mid-run checkpoints (0: none).
    :param tensorboard: write TensorBoard logs to ``OUT/tensorboard``.
    :param scenario: UAVAoIConfig fields changed from the defaults (not ``aoi_weight``).
    :param hyperparams: changes to the learners' defaults: ``common``, then per learner.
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

    def __post_init__(self) -> None:
        where = f"preset {self.name!r}"
        if not isinstance(self.description, str):
            raise BenchmarkError(f"{where}: description must be a string")
        for key in ("small_budget", "tensorboard"):
            if not isinstance(getattr(self, key), bool):
                raise BenchmarkError(f"{where}: {key} must be true or false")
        for key, known in (("learners", LEARNERS), ("heuristics", HEURISTICS)):
            values = getattr(self, key)
            unknown = [value for value in values if value not in known]
            if unknown:
                raise BenchmarkError(
                    f"{where}: unknown {key} {unknown}; choose from {sorted(known)}"
                )
            if len(set(values)) != len(values):
                raise BenchmarkError(f"{where}: {key} lists a method twice: {list(values)}")
        if not self.learners and not self.heuristics:
            raise BenchmarkError(f"{where}: learners and heuristics are both empty")
        if not self.aoi_weights or len(set(self.aoi_weights)) != len(self.aoi_weights):
            raise BenchmarkError(f"{where}: aoi_weights must be distinct values, at least one")
        for value in (*self.aoi_weights, self.curve_aoi_weight):
            if not isinstance(value, float) or not 0.0 <= value <= 1.0:
                raise BenchmarkError(f"{where}: every aoi_weight must be in [0, 1], got {value}")
        if not self.seeds or len(set(self.seeds)) != len(self.seeds):
            raise BenchmarkError(f"{where}: seeds must be distinct integers, at least one")
        try:
            for seed in self.seeds:
                check_training_seed(seed)
        except ValueError as error:
            raise BenchmarkError(f"{where}: {error}") from None
        minimum = {
            "env_steps": 1,
            "n_envs": 1,
            "eval_episodes": 1,
            "eval_seed": 0,
            "curve_every_env_steps": 0,
            "curve_episodes": 1,
            "checkpoint_every_env_steps": 0,
        }
        for key, low in minimum.items():
            _check_int(where, key, getattr(self, key), low)
        if self.learning_starts_env_steps is not None:
            _check_int(where, "learning_starts_env_steps", self.learning_starts_env_steps, 0)
        if not isinstance(self.scenario, dict) or "aoi_weight" in self.scenario:
            raise BenchmarkError(
                f"{where}: scenario must be a mapping of UAVAoIConfig fields without "
                "aoi_weight (the lambdas come from aoi_weights)"
            )
        try:
            UAVAoIConfig.from_dict(self.scenario)
        except ValueError as error:
            raise BenchmarkError(f"{where}: scenario: {error}") from None
        allowed = {"common", *LEARNERS}
        if not isinstance(self.hyperparams, dict) or not set(self.hyperparams) <= allowed:
            raise BenchmarkError(
                f"{where}: hyperparams must map 'common' or learner names to SB3 kwargs, got "
                f"keys {sorted(self.hyperparams) if isinstance(self.hyperparams, dict) else []}"
            )
        for key, value in self.hyperparams.items():
            if not isinstance(value, dict):
                raise BenchmarkError(f"{where}: hyperparams.{key} must be a mapping")

    @classmethod
    def from_dict(cls, name: str, values: dict[str, Any]) -> BenchmarkPreset:
        """Build a preset from YAML data; unknown or missing keys raise BenchmarkError.

        :param name: the preset's name.
        :param values: its keys (those of ``BenchmarkPreset`` but ``name``).
        """
        if not isinstance(values, dict):
            raise BenchmarkError(f"preset {name!r} must be a mapping, got {type(values).__name__}")
        keys = [f for f in cls.__dataclass_fields__ if f != "name"]
        unknown = sorted(set(values) - set(keys))
        missing = [
            key for key in keys if key not in values and key not in ("scenario", "hyperparams")
        ]
        if unknown or missing:
            raise BenchmarkError(
                f"preset {name!r}: unknown keys {unknown}, missing keys {missing}; a preset "
                f"has the keys {keys}"
            )
        values = copy.deepcopy(values)
        for key in ("learners", "heuristics", "seeds"):
            values[key] = tuple(values[key] or ())
        values["aoi_weights"] = tuple(_as_float(v) for v in values["aoi_weights"] or ())
        values["curve_aoi_weight"] = _as_float(values["curve_aoi_weight"])
        values["scenario"] = values.get("scenario") or {}
        values["hyperparams"] = values.get("hyperparams") or {}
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
        """SB3 timesteps per env step: N for a per-agent learner, 1 centralized, 0 heuristic."""
        if method in self.heuristics:
            return 0
        from sb3_uav.training import slots_per_env

        return slots_per_env(get_learner(method), self.base_config)

    def learner_hyperparams(self, method: str) -> dict[str, Any]:
        """The changes to ``method``'s defaults: ``common``, the learner's own, the warm-up."""
        changes = merge_hyperparams(
            self.hyperparams.get("common", {}), self.hyperparams.get(method, {})
        )
        if self.learning_starts_env_steps is not None:
            changes["learning_starts"] = (
                self.learning_starts_env_steps * self.timesteps_per_env_step(method)
            )
        return changes

    def jobs(self) -> list[Job]:
        """Every run of the preset: learners, then heuristics, each over lambdas and seeds."""
        return [
            Job(method, "learner" if method in self.learners else "heuristic", weight, seed)
            for method in (*self.learners, *self.heuristics)
            for weight in self.aoi_weights
            for seed in self.seeds
        ]

    def settings(self, job: Job) -> dict[str, Any]:
        """What determines ``job``'s result; a finished run made with other settings is not
        reused (see :func:`run_benchmark`)."""
        settings: dict[str, Any] = {
            "kind": job.kind,
            "scenario": self.config(job.aoi_weight).to_dict(),
            "eval_episodes": self.eval_episodes,
            "eval_seed": self.eval_seed,
        }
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
            )
        # The JSON round trip makes tuples lists, as a run file read back has them.
        return json.loads(json.dumps(settings))

    def budget_line(self) -> str:
        """One line on the training budget in env steps and timesteps."""
        config = self.base_config
        episodes = self.env_steps / config.episode_length
        return (
            f"{self.env_steps:,} env steps ({episodes:,.0f} episodes of {config.episode_length}) "
            f"per learner run = {self.env_steps * config.num_uavs:,} SB3 timesteps for the "
            f"per-agent learners (x N = {config.num_uavs}), {self.env_steps:,} for maddpg/matd3"
        )


@dataclass(frozen=True)
class Job:
    """One run: a method at one lambda and seed.

    :param method: learner or heuristic name.
    :param kind: ``"learner"`` or ``"heuristic"``.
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
    NAME and each key it gives replaces that preset's value.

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
        values = yaml.safe_load(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as error:
        raise BenchmarkError(f"preset file {str(path)!r} is not valid YAML: {error}") from None
    if not isinstance(values, dict):
        raise BenchmarkError(f"preset file {str(path)!r} must hold a mapping")
    base = values.pop("base", None)
    if base is not None:
        if base not in presets:
            raise BenchmarkError(
                f"preset file {str(path)!r}: base {base!r} is not a built-in preset "
                f"({', '.join(sorted(presets))})"
            )
        values = {**presets[base], **values}
    return BenchmarkPreset.from_dict(path.stem, values)


# --------------------------------------------------------------------------- runs


def run_path(out: Path, job: Job) -> Path:
    """The result file of a finished ``job``."""
    return Path(out) / "runs" / f"{job.name}.json"


def run_job(preset: BenchmarkPreset, job: Job, out: str | Path, device: str = "cpu") -> dict:
    """Train (learners) and evaluate one run; write and return its record.

    The record goes to :func:`run_path` atomically (temporary file, then rename), so a run
    file exists only for a finished run. Mid-run checkpoints are deleted at the end.

    :param preset: the benchmark's preset.
    :param job: the run.
    :param out: the output folder.
    :param device: torch device of the learners.
    """
    from sb3_uav.training import TrainingRun, observation_fn_of, train

    out = Path(out)
    runs = out / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    config = preset.config(job.aoi_weight)
    per_step = preset.timesteps_per_env_step(job.method)
    curve: list[dict[str, Any]] = []
    start = time.perf_counter()
    start_cpu = time.process_time()
    cpu_before = 0.0
    if job.kind == "learner":
        learner = get_learner(job.method)
        timesteps = preset.env_steps * per_step
        checkpoint_every = preset.checkpoint_every_env_steps * per_step
        run = TrainingRun(
            algo=job.method,
            config=config,
            timesteps=timesteps,
            seed=job.seed,
            n_envs=preset.n_envs,
            hyperparams=preset.learner_hyperparams(job.method),
            out=runs / "models" / job.name,
            tensorboard_log=str(out / "tensorboard") if preset.tensorboard else None,
            checkpoint_freq=checkpoint_every if checkpoint_every > 0 else timesteps + 1,
            eval_freq=preset.curve_every_env_steps * per_step,
            eval_episodes=preset.curve_episodes,
            device=device,
        )
        curve_file = runs / f"{job.name}.curve.jsonl"
        _keep_curve_up_to_checkpoint(curve_file, run)
        # CPU seconds of this process (one torch thread per worker) plus, for a resumed run,
        # those its earlier part had spent up to its last kept curve point.
        kept = _read_curve(curve_file) if curve_file.exists() else []
        cpu_before = float(kept[-1].get("cpu_seconds", 0.0)) if kept else 0.0

        def record_point(num_timesteps: int, result: Any) -> bool:
            point = {
                "timesteps": int(num_timesteps),
                "cpu_seconds": cpu_before + time.process_time() - start_cpu,
                "summary": result.summary(),
            }
            with open(curve_file, "a", encoding="utf-8") as handle:
                handle.write(json.dumps(point) + "\n")
            return True

        model = train(run, resume=True, progress_bar=False, on_eval=record_point)
        curve = _read_curve(curve_file)
        policy, observation_fn = model, observation_fn_of(learner)
        model_file: str | None = str(run.model_path.relative_to(out))
    else:
        timesteps = 0
        policy, observation_fn = make_heuristic(job.method, config, seed=job.seed), None
        model_file = None
    train_seconds = time.perf_counter() - start
    train_cpu_seconds = cpu_before + time.process_time() - start_cpu
    result = evaluate_policy(
        policy,
        config,
        n_episodes=preset.eval_episodes,
        seed=preset.eval_seed,
        observation_fn=observation_fn,
    )
    eval_seconds = time.perf_counter() - start - train_seconds
    record = {
        **asdict(job),
        "name": job.name,
        "settings": preset.settings(job),
        "env_steps": preset.env_steps if job.kind == "learner" else 0,
        "timesteps": timesteps,
        "timesteps_per_env_step": per_step,
        "train_seconds": train_seconds,
        "train_cpu_seconds": train_cpu_seconds,
        "eval_seconds": eval_seconds,
        "wall_seconds": train_seconds + eval_seconds,
        "model": model_file,
        "evaluation": {
            "summary": result.summary(),
            "episodes": {name: getattr(result, name).tolist() for name in METRICS},
        },
        "curve": curve,
    }
    path = run_path(out, job)
    temporary = path.with_suffix(".json.tmp")
    temporary.write_text(json.dumps(record, indent=1), encoding="utf-8")
    os.replace(temporary, path)
    if job.kind == "learner":
        # Replay-buffer checkpoints are large and only serve an unfinished run.
        shutil.rmtree(run.checkpoint_dir, ignore_errors=True)
        (runs / f"{job.name}.curve.jsonl").unlink(missing_ok=True)
    return record


def _keep_curve_up_to_checkpoint(curve_file: Path, run: Any) -> None:
    """Drop curve points a restarted run will evaluate again (all of them without a
    checkpoint to resume from, else those after the checkpoint's step)."""
    from sb3_uav.callbacks import list_checkpoints

    if not curve_file.exists():
        return
    checkpoints = list_checkpoints(run.checkpoint_dir, run.name)
    if not checkpoints:
        curve_file.unlink()
        return
    steps = checkpoints[-1][0]
    kept = [p for p in _read_curve(curve_file) if p["timesteps"] <= steps]
    curve_file.write_text("".join(json.dumps(p) + "\n" for p in kept), encoding="utf-8")


def _read_curve(curve_file: Path) -> list[dict[str, Any]]:
    if not curve_file.exists():
        return []
    points: dict[int, dict[str, Any]] = {}
    for line in curve_file.read_text(encoding="utf-8").splitlines():
        if line.strip():
            point = json.loads(line)
            points[point["timesteps"]] = point
    return [points[steps] for steps in sorted(points)]


def _init_worker() -> None:
    import torch

    # K workers on K cores: one thread each avoids oversubscription.
    torch.set_num_threads(1)


@dataclass
class BenchmarkSummary:
    """What one ``run_benchmark`` call did.

    :param preset: the preset's name.
    :param jobs: worker processes.
    :param runs: runs in the preset.
    :param trained: runs done by this call.
    :param skipped: finished runs found and reused.
    :param failed: ``{run name: error}`` of the runs that raised.
    :param wall_seconds: wall time of the call.
    """

    preset: str
    jobs: int
    runs: int
    trained: int
    skipped: int
    failed: dict[str, str]
    wall_seconds: float


def run_benchmark(
    preset: BenchmarkPreset,
    out: str | Path,
    jobs: int = 1,
    progress_bar: bool = True,
    device: str = "cpu",
) -> BenchmarkSummary:
    """Run every unfinished run of ``preset`` into ``out`` and write all outputs.

    A run whose file exists is skipped; if that file was made with other settings (budget,
    scenario, hyperparameters, evaluation) BenchmarkError is raised before anything runs, so
    results of different settings are never mixed. With ``jobs == 1`` the runs execute in this
    process (on one torch thread, restored afterwards), else in ``jobs`` spawned processes.

    :param preset: what to run.
    :param out: the output folder.
    :param jobs: runs at once (>= 1).
    :param progress_bar: show a progress bar over the runs.
    :param device: torch device of the learners.
    """
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise BenchmarkError(f"jobs must be an integer >= 1, got {jobs!r}")
    out = Path(out)
    start = time.perf_counter()
    all_jobs = preset.jobs()
    pending = []
    for job in all_jobs:
        path = run_path(out, job)
        if path.exists():
            _check_settings(preset, job, path)
        else:
            pending.append(job)
    pending.sort(key=lambda job: -_RELATIVE_COST.get(job.method, 0))
    out.mkdir(parents=True, exist_ok=True)
    (out / "preset.yaml").write_text(
        yaml.safe_dump({"name": preset.name, **preset.to_dict()}, sort_keys=False),
        encoding="utf-8",
    )
    failed: dict[str, str] = {}
    bar = tqdm(total=len(pending), desc="benchmark runs", unit="run", disable=not progress_bar)
    try:
        if jobs == 1:
            import torch

            threads = torch.get_num_threads()
            torch.set_num_threads(1)
            try:
                for job in pending:
                    try:
                        run_job(preset, job, out, device)
                    except Exception as error:  # one bad run must not stop the others
                        failed[job.name] = f"{type(error).__name__}: {error}"
                    bar.set_postfix_str(job.name)
                    bar.update(1)
            finally:
                torch.set_num_threads(threads)
        else:
            context = multiprocessing.get_context("spawn")
            with ProcessPoolExecutor(jobs, mp_context=context, initializer=_init_worker) as pool:
                futures: dict[Future, Job] = {
                    pool.submit(run_job, preset, job, out, device): job for job in pending
                }
                try:
                    for future in as_completed(futures):
                        job = futures[future]
                        error = future.exception()
                        if error is not None:
                            failed[job.name] = f"{type(error).__name__}: {error}"
                        bar.set_postfix_str(job.name)
                        bar.update(1)
                except KeyboardInterrupt:
                    pool.shutdown(wait=False, cancel_futures=True)
                    raise
    finally:
        bar.close()
    summary = BenchmarkSummary(
        preset=preset.name,
        jobs=jobs,
        runs=len(all_jobs),
        trained=len(pending) - len(failed),
        skipped=len(all_jobs) - len(pending),
        failed=failed,
        wall_seconds=time.perf_counter() - start,
    )
    if pending:
        # A call that only reused finished runs adds nothing to the record of the work done.
        invocations = [*read_invocations(out), asdict(summary)]
        (out / "summary.json").write_text(
            json.dumps({"invocations": invocations}, indent=1), encoding="utf-8"
        )
    records = [
        json.loads(run_path(out, job).read_text(encoding="utf-8"))
        for job in all_jobs
        if run_path(out, job).exists()
    ]
    write_tables(records, preset, out)
    if records:
        draw(out)
    return summary


def _check_settings(preset: BenchmarkPreset, job: Job, path: Path) -> None:
    record = json.loads(path.read_text(encoding="utf-8"))
    expected = preset.settings(job)
    found = record.get("settings", {})
    if found != expected:
        differing = sorted(k for k in set(expected) | set(found) if expected.get(k) != found.get(k))
        raise BenchmarkError(
            f"{path} was made with other settings than preset {preset.name!r} (differing: "
            f"{', '.join(differing)}); use another --out folder, or delete that file to redo "
            "the run"
        )


# --------------------------------------------------------------------------- tables


def write_tables(records: list[dict[str, Any]], preset: BenchmarkPreset, out: Path) -> None:
    """Write ``results.csv``, ``episodes.csv`` and ``curves.csv`` from run records."""
    config = preset.base_config
    watts = config.max_energy_j / config.slot_s
    results, episodes, curves = [], [], []
    for record in records:
        key = {k: record[k] for k in ("method", "aoi_weight", "seed")}
        summary = record["evaluation"]["summary"]
        values = record["evaluation"]["episodes"]
        results.append(
            {
                **key,
                "kind": record["kind"],
                "env_steps": record["env_steps"],
                "timesteps": record["timesteps"],
                "timesteps_per_env_step": record["timesteps_per_env_step"],
                "episodes_trained": record["env_steps"] / config.episode_length,
                "eval_episodes": len(values["mean_aoi"]),
                **{
                    name: value
                    for metric in METRICS
                    for name, value in (
                        (metric, summary[metric]["mean"]),
                        (f"{metric}_ci95", summary[metric]["ci95"]),
                    )
                },
                "train_seconds": record["train_seconds"],
                # Runs recorded before CPU time was measured have none.
                "train_cpu_seconds": record.get("train_cpu_seconds", float("nan")),
                "eval_seconds": record["eval_seconds"],
                "wall_seconds": record["wall_seconds"],
            }
        )
        for episode in range(len(values["mean_aoi"])):
            episodes.append({**key, "episode": episode, **{m: values[m][episode] for m in METRICS}})
        for point in record["curve"]:
            env_steps = point["timesteps"] / record["timesteps_per_env_step"]
            point_summary = point["summary"]
            curves.append(
                {
                    **key,
                    "timesteps": point["timesteps"],
                    "env_steps": env_steps,
                    "episodes": env_steps / config.episode_length,
                    "cpu_seconds": point.get("cpu_seconds", float("nan")),
                    **{
                        name: value
                        for metric in METRICS
                        for name, value in (
                            (metric, point_summary[metric]["mean"]),
                            (f"{metric}_ci95", point_summary[metric]["ci95"]),
                        )
                    },
                    "power_w": point_summary["mean_energy"]["mean"] * watts,
                    "power_w_ci95": point_summary["mean_energy"]["ci95"] * watts,
                }
            )
    _write_csv(out / "results.csv", RESULT_COLUMNS, results)
    _write_csv(out / "episodes.csv", EPISODE_COLUMNS, episodes)
    _write_csv(out / "curves.csv", CURVE_COLUMNS, curves)


def _write_csv(path: Path, columns: tuple[str, ...], rows: list[dict[str, Any]]) -> None:
    temporary = path.with_suffix(".csv.tmp")
    with open(temporary, "w", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)
    os.replace(temporary, path)


def read_csv(path: str | Path) -> list[dict[str, Any]]:
    """Rows of a benchmark CSV, numbers converted (``method``/``kind`` stay strings)."""
    with open(path, newline="", encoding="utf-8") as handle:
        return [
            {
                key: value if key in ("method", "kind") else _number(value)
                for key, value in row.items()
            }
            for row in csv.DictReader(handle)
        ]


def _number(text: str) -> int | float:
    try:
        return int(text)
    except ValueError:
        return float(text)


@dataclass
class BenchmarkResults:
    """A benchmark's tables, as read back by :func:`load_results`.

    :param results: ``results.csv`` rows (one per method x lambda x seed).
    :param episodes: ``episodes.csv`` rows (one per evaluated layout).
    :param curves: ``curves.csv`` rows (learning-curve points).
    :param preset: the preset that made them.
    :param invocations: the summary of every call that ran runs (``summary.json``).
    """

    results: list[dict[str, Any]]
    episodes: list[dict[str, Any]]
    curves: list[dict[str, Any]]
    preset: BenchmarkPreset
    invocations: list[dict[str, Any]] = field(default_factory=list)

    @property
    def config(self) -> UAVAoIConfig:
        """The scenario (at the default lambda; only lambda varies across runs)."""
        return self.preset.base_config

    @property
    def methods(self) -> list[str]:
        """Methods present, learners first in the preset's order."""
        return plots.method_order(self.results, (*self.preset.learners, *self.preset.heuristics))

    def aggregated(self) -> list[dict[str, Any]]:
        """Per method and lambda over seeds (:func:`sb3_uav.plots.aggregate`)."""
        return plots.aggregate(self.episodes)

    def hypervolumes(self) -> list[dict[str, Any]]:
        """Per method, its front's normalised hypervolume (:func:`sb3_uav.plots.hypervolumes`)."""
        volumes = plots.hypervolumes(self.aggregated(), self.config, self.results)
        order = self.methods
        return sorted(volumes, key=lambda v: order.index(v["method"]))


def load_results(out: str | Path) -> BenchmarkResults:
    """Read a benchmark's output folder (the CSV tables and ``preset.yaml``)."""
    out = Path(out)
    needed = ("results.csv", "episodes.csv", "curves.csv", "preset.yaml")
    missing = [name for name in needed if not (out / name).exists()]
    if missing:
        raise BenchmarkError(
            f"{out} is not a benchmark output folder: {', '.join(missing)} not found "
            "(run `sb3-uav benchmark --out` there first)"
        )
    values = yaml.safe_load((out / "preset.yaml").read_text(encoding="utf-8"))
    preset = BenchmarkPreset.from_dict(values.pop("name"), values)
    return BenchmarkResults(
        results=read_csv(out / "results.csv"),
        episodes=read_csv(out / "episodes.csv"),
        curves=read_csv(out / "curves.csv"),
        preset=preset,
        invocations=read_invocations(out),
    )


def read_invocations(out: str | Path) -> list[dict[str, Any]]:
    """The ``BenchmarkSummary`` of every call that ran runs into ``out`` (``summary.json``)."""
    path = Path(out) / "summary.json"
    if not path.exists():
        return []
    return json.loads(path.read_text(encoding="utf-8"))["invocations"]


def draw(out: str | Path) -> BenchmarkResults:
    """Write the three figures and ``table.md`` from the tables in ``out``."""
    out = Path(out)
    loaded = load_results(out)
    aggregated = loaded.aggregated()
    order = loaded.methods
    figures = {
        "fig3_learning_curves.png": plots.plot_learning_curves(
            loaded.curves, loaded.preset.curve_aoi_weight, methods=plots.FIG3_METHODS
        ),
        "fig4_pareto.png": plots.plot_pareto(aggregated, methods=order),
        "hypervolume.png": plots.plot_hypervolume(loaded.hypervolumes()),
    }
    for name, figure in figures.items():
        figure.savefig(out / name, dpi=120)
    (out / "table.md").write_text(markdown_table(loaded), encoding="utf-8")
    return loaded


def markdown_table(loaded: BenchmarkResults) -> str:
    """The markdown report: budget, per method and lambda over seeds, hypervolumes."""
    preset, config = loaded.preset, loaded.config
    aggregated = loaded.aggregated()
    order = loaded.methods
    many_seeds = any(row["n_seeds"] > 1 for row in aggregated)
    lines = [f"# Benchmark: preset `{preset.name}`", ""]
    if preset.small_budget:
        lines += [
            "**Small budget**: far below the paper's 50,000 training episodes per run; "
            "these numbers check the pipeline, they do not reproduce the paper.",
            "",
        ]
    lines += [
        f"- budget: {preset.budget_line()}",
        f"- lambdas: {', '.join(f'{w:g}' for w in preset.aoi_weights)}; seeds: "
        f"{', '.join(str(s) for s in preset.seeds)}",
        f"- evaluation: the same {preset.eval_episodes} held-out layouts for every method "
        f"(evaluation seed {preset.eval_seed}); scenario N = {config.num_uavs} UAVs, "
        f"K = {config.num_sensors} SNs, T = {config.episode_length} slots",
    ]
    if loaded.invocations:
        last = loaded.invocations[-1]
        wall = sum(call["wall_seconds"] for call in loaded.invocations)
        total = sum(float(r["wall_seconds"]) for r in loaded.results)
        lines.append(
            f"- wall time: {wall:.0f} s in {len(loaded.invocations)} invocation(s) (the last: "
            f"{last['wall_seconds']:.0f} s with {last['jobs']} job(s), {last['trained']} runs "
            f"done, {last['skipped']} reused); sum of the runs' own times: {total:.0f} s"
        )
    lines += [
        "",
        "Mean over seeds ± half-width of the 95% CI over the held-out layouts (each layout's "
        "value averaged over the seeds first)."
        + (" The `seeds ±` columns are the 95% CI over the seeds' means." if many_seeds else ""),
        "",
    ]
    header = [
        "method",
        "λ",
        "seeds",
        "mean AoI (slots)",
        "energy (C/C_max)",
        "collisions",
        "return",
    ]
    if many_seeds:
        header += ["AoI seeds ±", "energy seeds ±"]
    lines += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for method in order:
        for row in sorted(
            (r for r in aggregated if r["method"] == method), key=lambda r: r["aoi_weight"]
        ):
            cells = [
                method,
                f"{row['aoi_weight']:g}",
                str(row["n_seeds"]),
                *(
                    _with_ci(row[m], row[f"{m}_ci95"])
                    for m in ("mean_aoi", "mean_energy", "collisions", "episode_return")
                ),
            ]
            if many_seeds:
                cells += [
                    _number_text(row["mean_aoi_seed_ci95"]),
                    _number_text(row["mean_energy_seed_ci95"]),
                ]
            lines.append("| " + " | ".join(cells) + " |")
    ideal, worst = plots.objective_bounds(config)
    reference = plots.hypervolume_reference(config)
    lines += [
        "",
        "## Hypervolume of each method's AoI/energy front",
        "",
        f"Objectives normalised so that the ideal (AoI {ideal[0]:g} slot, energy C_min/C_max "
        f"= {ideal[1]:.4f}) is 0 and the worst corner (AoI {worst[0]:g} slots = 1 + (T+1)/2, "
        "no SN ever served; energy 1, full speed every slot) is 1. The common reference point "
        f"lies {plots.REFERENCE_MARGIN:.0%} of the range beyond the worst corner (AoI "
        f"{reference[0]:.4g}, energy {reference[1]:.4g}); hypervolume = the area the front "
        "dominates over the area of the box from the ideal to the reference point, in [0, 1].",
        "",
        "| method | hypervolume | non-dominated λ |"
        + (" per-seed mean ± 95% CI |" if many_seeds else ""),
        "|---|---|---|" + ("---|" if many_seeds else ""),
    ]
    for volume in loaded.hypervolumes():
        cells = [
            volume["method"],
            f"{volume['hypervolume']:.4f}",
            ", ".join(f"{w:g}" for w in volume["front_aoi_weights"]),
        ]
        if many_seeds:
            cells.append(_with_ci(volume["seed_mean"], volume["seed_ci95"]))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _with_ci(mean: float, half_width: float) -> str:
    if math.isnan(half_width):
        return _number_text(mean)
    # Round-off of a constant sample (e.g. greedy's full-speed energy) is shown as 0.
    half_width = 0.0 if half_width <= 1e-9 * max(1.0, abs(mean)) else half_width
    return f"{mean:.4g} ± {half_width:.2g}"


def _number_text(value: float) -> str:
    return "n/a" if math.isnan(value) else f"{value:.4g}"


# --------------------------------------------------------------------------- CLI


def run(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """Run ``sb3-uav benchmark`` with parsed arguments; return the exit code.

    The arguments are added by ``sb3_uav.cli`` (the parser is built without this module's
    imports).
    """
    if args.list_presets:
        for name, values in builtin_presets().items():
            print(f"{name}: {' '.join(str(values.get('description', '')).split())}")
        return 0
    if args.replot:
        try:
            draw(args.out)
        except BenchmarkError as error:
            parser.error(f"--replot: {error}")
        print(f"redrew the figures and table.md in {args.out}")
        return 0
    try:
        preset = load_preset(args.preset)
    except BenchmarkError as error:
        parser.error(f"--preset: {error}")
    print(f"preset {preset.name}: {' '.join(preset.description.split())}")
    if preset.small_budget:
        print("SMALL BUDGET: a quick check of the pipeline, not a reproduction of the paper.")
    print(f"budget: {preset.budget_line()}")
    print(f"{len(preset.jobs())} runs into {args.out} with {args.jobs} job(s)")
    try:
        summary = run_benchmark(
            preset, args.out, jobs=args.jobs, progress_bar=not args.no_progress, device=args.device
        )
    except BenchmarkError as error:
        parser.error(str(error))
    except KeyboardInterrupt:
        print(f"interrupted: finished runs are kept in {args.out}/runs; rerun to resume")
        return 130
    table = Path(args.out) / "table.md"
    if table.exists():
        print(table.read_text(encoding="utf-8"))
    print(
        f"{summary.trained} runs done, {summary.skipped} reused, {len(summary.failed)} failed, "
        f"in {summary.wall_seconds:.0f} s; outputs in {args.out}"
    )
    for name, error in summary.failed.items():
        print(f"FAILED {name}: {error}")
    return 1 if summary.failed else 0


def _check_int(where: str, key: str, value: Any, low: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise BenchmarkError(f"{where}: {key} must be an integer >= {low}, got {value!r}")


def _as_float(value: Any) -> Any:
    # YAML reads 0 and 1 as ints; a lambda is a float either way.
    return float(value) if isinstance(value, int) and not isinstance(value, bool) else value
