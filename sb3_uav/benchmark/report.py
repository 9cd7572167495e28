"""Benchmark tables and report: the CSV tables, reading them back, the figures and table.md.

:func:`write_tables` writes, from the run records, ``results.csv`` (one row per method x
lambda x seed: means, 95% CI half-widths over the layouts, budget, wall and CPU time),
``episodes.csv`` (every evaluated layout) and ``curves.csv`` (learning-curve points, with the
CPU seconds spent up to each). :func:`load_results` reads a benchmark's folder back (tables
written before a column existed load with NaN in it), and :func:`draw` writes the figures
(:mod:`sb3_uav.analysis.plots`) and ``table.md`` (:func:`markdown_table`) from the tables alone,
which
is what ``sb3-uav benchmark --replot`` runs.
"""

from __future__ import annotations

import csv
import functools
import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sb3_uav.analysis import plot_data, plots
from sb3_uav.analysis.plot_data import number_text, with_ci
from sb3_uav.benchmark.preset import BenchmarkError, BenchmarkPreset
from sb3_uav.envs.config import UAVAoIConfig
from sb3_uav.evaluation import EVAL_SEED_OFFSET, METRICS
from sb3_uav.files import read_yaml_mapping, write_csv, write_text_atomic, write_with

__all__ = [
    "CURVE_COLUMNS",
    "EPISODE_COLUMNS",
    "FIGURES",
    "LATER_COLUMNS",
    "RESULT_COLUMNS",
    "BenchmarkResults",
    "draw",
    "load_results",
    "markdown_table",
    "read_csv",
    "read_invocations",
    "write_csv",
    "write_tables",
]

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
FIGURES = ("fig3_learning_curves.png", "fig4_pareto.png", "hypervolume.png")
"""The figures :func:`draw` writes into a benchmark's folder."""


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
    write_csv(out / "results.csv", results, RESULT_COLUMNS)
    write_csv(out / "episodes.csv", episodes, EPISODE_COLUMNS)
    write_csv(out / "curves.csv", curves, CURVE_COLUMNS)


LATER_COLUMNS = frozenset({"cpu_seconds", "train_cpu_seconds"})
"""Columns added after the first tables were written: a table without one loads with NaN
there. Every other column of ``columns`` is required (:func:`read_csv`)."""

TEXT_COLUMNS = ("method", "kind")
"""The columns that hold names; every other column of the tables holds numbers."""

KINDS = ("learner", "model", "heuristic")
"""The ``kind`` of a run (``sb3_uav.benchmark.preset.Job``)."""


def _integer(value: Any) -> bool:
    return isinstance(value, int) and value >= 0


def _real(value: Any, low: float = -math.inf, nan: bool = False) -> bool:
    if isinstance(value, int | float) and math.isnan(value):
        return nan
    return isinstance(value, int | float) and math.isfinite(value) and value >= low


_COUNTS = ("episode", "eval_episodes", "timesteps_per_env_step")
_AMOUNTS = ("env_steps", "timesteps", "episodes", "episodes_trained", "power_w", "train_seconds",
            "eval_seconds", "wall_seconds")  # fmt: skip
_HALF_WIDTHS = (*(f"{metric}_ci95" for metric in METRICS), "power_w_ci95", *LATER_COLUMNS)

CELLS: dict[str, tuple[str, Callable[[Any], bool]]] = {
    "kind": (f"one of {', '.join(KINDS)}", lambda value: value in KINDS),
    "aoi_weight": ("a lambda in [0, 1]", lambda value: _real(value, 0.0) and value <= 1.0),
    "seed": (
        f"a training seed, an integer in [0, {EVAL_SEED_OFFSET})",
        lambda value: _integer(value) and value < EVAL_SEED_OFFSET,
    ),
    **dict.fromkeys(_COUNTS, ("an integer >= 0", _integer)),
    **dict.fromkeys(_AMOUNTS, ("a finite number >= 0", lambda value: _real(value, 0.0))),
    **dict.fromkeys(METRICS, ("a finite number", _real)),
    **dict.fromkeys(
        _HALF_WIDTHS, ("a finite number >= 0 or nan", lambda value: _real(value, 0.0, nan=True))
    ),
}
"""What each column of the tables holds (a description for the message, and its check):
:func:`read_csv` refuses a row whose cell is not that, so ``--replot`` never draws a NaN
metric, an unknown kind, a negative seed or a lambda outside [0, 1]."""


def read_csv(path: str | Path, columns: Sequence[str] = ()) -> list[dict[str, Any]]:
    """Rows of a benchmark CSV, numbers converted (``method``/``kind`` stay strings).

    :param path: the CSV file.
    :param columns: columns every row must have: those the file lacks are NaN when they are
        among ``LATER_COLUMNS`` (a table written before the column existed, e.g.
        ``cpu_seconds``), else the file is refused. A column the file has beyond them is read
        as a number where it holds one, as text otherwise.
    :raises BenchmarkError: naming the file (and the line) and what is wrong: it cannot be
        read, is not UTF-8 text (a binary file), is empty, its header lacks a column (another
        table), a row has another number of cells than the header (a row cut off while
        written), a name is empty, a cell of ``columns`` is not a number or not what
        :data:`CELLS` allows in its column (a NaN metric, an unknown kind, a seed -7).
    """
    path = Path(path)
    try:
        with open(path, newline="", encoding="utf-8") as handle:
            reader = csv.reader(handle)
            # (line number, cells) of each non-blank line; blank lines are skipped, as
            # csv.DictReader does.
            lines = [(reader.line_num, cells) for cells in reader if cells]
    except UnicodeDecodeError:
        raise BenchmarkError(f"{path} is not a CSV table: it is not UTF-8 text") from None
    except csv.Error as error:  # e.g. a NUL byte
        raise BenchmarkError(f"{path} is not a CSV table: {error}") from None
    except OSError as error:
        raise BenchmarkError(f"cannot read {path}: {error.strerror or error}") from None
    if not lines:
        raise BenchmarkError(f"{path} is empty: it has no header line")
    (_, header), body = lines[0], lines[1:]
    repeated = sorted({name for name in header if header.count(name) > 1})
    missing = [name for name in columns if name not in header and name not in LATER_COLUMNS]
    if repeated or missing:
        problem = f"repeats the columns {repeated}" if repeated else f"lacks the columns {missing}"
        raise BenchmarkError(
            f"{path} is not a table of this benchmark: its header {problem} (a {path.name} "
            "holds the columns " + ", ".join(columns) + ")"
        )
    required = set(columns)
    rows = []
    for line, cells in body:
        where = f"{path} line {line}"
        if len(cells) != len(header):
            raise BenchmarkError(
                f"{where}: {len(cells)} cells for the {len(header)} columns of the header (a "
                "row cut off while it was written?)"
            )
        row: dict[str, Any] = {}
        for name, text in zip(header, cells, strict=True):
            if name in TEXT_COLUMNS:
                if not text:
                    raise BenchmarkError(f"{where}: {name} is empty")
                row[name] = text
                continue
            try:
                row[name] = _number(text)
            except ValueError:
                if name in required:
                    raise BenchmarkError(
                        f"{where}: {name} must be a number, got {text!r}"
                    ) from None
                row[name] = text
        for name in columns:
            row.setdefault(name, math.nan)
            allowed, check = CELLS.get(name, ("", None))
            if check is not None and not check(row[name]):
                raise BenchmarkError(f"{where}: {name} must be {allowed}, got {row[name]!r}")
        rows.append(row)
    return rows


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
        return plot_data.method_order(self.results, self.preset.methods)

    def aggregated(self) -> list[dict[str, Any]]:
        """Per method and lambda over seeds (:func:`sb3_uav.analysis.plot_data.aggregate`)."""
        return plot_data.aggregate(self.episodes)

    def hypervolumes(self) -> list[dict[str, Any]]:
        """Per method, its front's normalised hypervolume
        (:func:`sb3_uav.analysis.plot_data.hypervolumes`)."""
        volumes = plot_data.hypervolumes(self.aggregated(), self.config, self.results)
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
    try:
        values = read_yaml_mapping(out / "preset.yaml", "the benchmark's preset record")
    except ValueError as error:
        raise BenchmarkError(str(error)) from None
    name = values.pop("name", None)
    if not isinstance(name, str) or not name:
        raise BenchmarkError(
            f"{out / 'preset.yaml'} is not a benchmark's preset record: it names no preset "
            "(a non-empty name)"
        )
    preset = BenchmarkPreset.from_dict(name, values)
    return BenchmarkResults(
        results=read_csv(out / "results.csv", RESULT_COLUMNS),
        episodes=read_csv(out / "episodes.csv", EPISODE_COLUMNS),
        curves=read_csv(out / "curves.csv", CURVE_COLUMNS),
        preset=preset,
        invocations=read_invocations(out),
    )


def read_invocations(out: str | Path) -> list[dict[str, Any]]:
    """The ``BenchmarkSummary`` of every call that ran runs into ``out`` (``summary.json``)."""
    path = Path(out) / "summary.json"
    if not path.exists():
        return []
    try:
        invocations = json.loads(path.read_text(encoding="utf-8"))["invocations"]
    except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError) as error:
        raise BenchmarkError(
            f"{path} is not a benchmark's summary (a JSON object with its invocations): "
            f"{type(error).__name__}: {error}"
        ) from None
    keys = ("wall_seconds", "jobs", "trained", "skipped")
    if not isinstance(invocations, list) or not all(
        isinstance(call, dict) and all(key in call for key in keys) for call in invocations
    ):
        raise BenchmarkError(
            f"{path} is not a benchmark's summary: its invocations must be a list of mappings "
            f"with {', '.join(keys)}"
        )
    return invocations


def draw(out: str | Path) -> BenchmarkResults:
    """Write the three figures and ``table.md`` from the tables in ``out``.

    Everything is computed before the first file is written, so tables that cannot be drawn
    leave the previous figures and ``table.md`` as they were.

    :param out: a benchmark's output folder.
    :raises BenchmarkError: the folder's tables cannot be read (:func:`load_results`), hold
        no run, or do not fit together (e.g. seeds evaluated on different layouts).
    """
    out = Path(out)
    loaded = load_results(out)
    if not loaded.results or not loaded.episodes:
        # A benchmark whose runs all failed has header-only tables and no figures.
        raise BenchmarkError(f"{out}: results.csv and episodes.csv hold no run: nothing to draw")
    fig3, fig4, hypervolume = FIGURES
    try:
        aggregated = loaded.aggregated()
        figures = {
            fig3: plots.plot_learning_curves(
                loaded.curves, loaded.preset.curve_aoi_weight, methods=plots.FIG3_METHODS
            ),
            fig4: plots.plot_pareto(aggregated, methods=loaded.methods),
            hypervolume: plots.plot_hypervolume(loaded.hypervolumes()),
        }
        table = markdown_table(loaded)
    except BenchmarkError:
        raise
    except ValueError as error:  # the data checks of sb3_uav.analysis.plot_data
        raise BenchmarkError(f"{out}: the tables do not fit together: {error}") from None
    for name, figure in figures.items():
        write_with(out / name, functools.partial(figure.savefig, dpi=120))
    write_text_atomic(out / "table.md", table)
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
                    with_ci(row[m], row[f"{m}_ci95"])
                    for m in ("mean_aoi", "mean_energy", "collisions", "episode_return")
                ),
            ]
            if many_seeds:
                cells += [
                    number_text(row["mean_aoi_seed_ci95"]),
                    number_text(row["mean_energy_seed_ci95"]),
                ]
            lines.append("| " + " | ".join(cells) + " |")
    ideal, worst = plot_data.objective_bounds(config)
    reference = plot_data.hypervolume_reference(config)
    lines += [
        "",
        "## Hypervolume of each method's AoI/energy front",
        "",
        f"Objectives normalised so that the ideal (AoI {ideal[0]:g} slot, energy C_min/C_max "
        f"= {ideal[1]:.4f}) is 0 and the worst corner (AoI {worst[0]:g} slots = 1 + (T+1)/2, "
        "no SN ever served; energy 1, full speed every slot) is 1. The common reference point "
        f"lies {plot_data.REFERENCE_MARGIN:.0%} of the range beyond the worst corner (AoI "
        f"{reference[0]:.4g}, energy {reference[1]:.4g}); hypervolume = the area the front "
        "dominates over the area of the box from the ideal to the reference point, in [0, 1].",
        "",
        "| method | hypervolume | non-dominated λ |"
        + (" per-seed mean ± 95% CI |" if many_seeds else ""),
        "|---|---|---|" + ("---|" if many_seeds else ""),
    ]
    volumes = loaded.hypervolumes()
    for volume in volumes:
        cells = [
            volume["method"],
            f"{volume['hypervolume']:.4f}",
            ", ".join(f"{w:g}" for w in volume["front_aoi_weights"]),
        ]
        if many_seeds:
            cells.append(with_ci(volume["seed_mean"], volume["seed_ci95"]))
        lines.append("| " + " | ".join(cells) + " |")
    lines += _hypervolume_note(config, volumes, aggregated)
    return "\n".join(lines) + "\n"


def _hypervolume_note(
    config: UAVAoIConfig, volumes: list[dict[str, Any]], aggregated: list[dict[str, Any]]
) -> list[str]:
    """The note under the hypervolume table: why a higher hypervolume need not be a better
    AoI, and each method that scores above others of a better AoI
    (:func:`sb3_uav.analysis.plot_data.hypervolume_inversions`)."""
    ideal, worst = plot_data.objective_bounds(config)
    lines = [
        "",
        "A higher hypervolume is not a better AoI. The measure is Pareto-compliant (a method "
        "whose points another method's front dominates on both objectives scores lower than "
        "it), and on the normalised axes 0.01 C_max of energy weighs as much as "
        f"{plot_data.aoi_per_energy(config) / 100:.2f} slots of mean AoI (the energy's range, "
        f"hovering to full speed, is {worst[1] - ideal[1]:.3f} C_max; the AoI's "
        f"{worst[0] - ideal[0]:g} slots): a policy that hovers near C_min, a collapsed learner "
        "among them, scores high whatever its AoI.",
    ]
    inversions = plot_data.hypervolume_inversions(volumes, aggregated)
    if inversions:
        lines.append("")

    def method(row: dict[str, Any], words: str = "") -> str:
        return (
            f"{row['method']} ({row['hypervolume']:.4f}: {words}{row['best_aoi']:.4g}, "
            f"{'lowest energy ' if words else ''}{row['lowest_energy']:.4f})"
        )

    for row in inversions:
        lower = ", ".join(method(other) for other in row["above"])
        lines.append(
            f"- {method(row, 'best mean AoI ')} scores above {lower}, whose best AoI is lower"
        )
    return lines
