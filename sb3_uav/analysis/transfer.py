"""Zero-shot transfer: trained models and baselines across team sizes and sensor counts.

A per-agent policy (CADTC, CADTC-noSC, DDPG, TD3, and the decentralized actor of MADDPG and
MATD3) reads a fixed-size observation (its nearest ``observed_sensors`` SNs and
``observed_uavs`` UAVs), so it can act in a team of any size N among any number K of SNs.
:func:`run_transfer` evaluates every method on held-out layouts at every point of a grid
``N x K`` and along a *density line*, the points ``K = round(sensors_per_uav * N)`` (the SNs per
UAV of the training scenario unless given), the same for every method, so all methods meet
the same layouts at each point. What a model cannot read (another observation size:
``observed_sensors`` or ``observed_uavs`` changed) is refused by
:func:`sb3_uav.evaluation.check_model` before anything runs.

The area: by default every point keeps the scenario's ``area_size_m`` (200 m); with
``area_scale="sqrt"`` the side grows as ``sqrt(N / N_0)`` (``N_0`` the scenario's team size), so
the area per UAV stays that of the training scenario, and with factors, one per team size,
the side is multiplied by them. The scenario's ``reward_mode`` is set to ``"team"``: it only
changes what a UAV is trained on, and evaluation scores the team reward whatever it is.

``sb3-uav transfer`` (:func:`run`, the arguments added by ``sb3_uav.cli.commands``) writes
``transfer.csv`` (:data:`COLUMNS`: one row per method x N x K, mean and 95% CI half-width of
each metric over the layouts), ``table.md``, one heat map per method (``heatmap_METHOD.png``:
mean AoI and return against N x K) and ``aoi_vs_uavs.png`` (mean AoI against N along the
density line, 95% CI bands).
"""

from __future__ import annotations

import argparse
import functools
import math
import re
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from sb3_uav.analysis.methods import Method, resolve_heuristic, resolve_model
from sb3_uav.baselines.heuristics import HEURISTICS
from sb3_uav.envs.config import UAVAoIConfig
from sb3_uav.evaluation import METRICS, ModelCheck, evaluate_on_heldout
from sb3_uav.progress import progress

__all__ = [
    "COLUMNS",
    "HEATMAP_METRICS",
    "LINE_FIGURE",
    "area_sides",
    "density_sensors",
    "load_methods",
    "markdown_table",
    "parse_area_scale",
    "parse_counts",
    "run",
    "run_transfer",
    "transfer_points",
    "write_report",
]

COLUMNS = (
    "method",
    "kind",
    "algo",
    "trained_num_uavs",
    "trained_num_sensors",
    "num_uavs",
    "num_sensors",
    "area_size_m",
    "in_grid",
    "on_density_line",
    "transfer",
    "episodes",
    "seed",
    *(name for metric in METRICS for name in (metric, f"{metric}_ci95")),
    "eval_seconds",
)
"""The columns of ``transfer.csv``. ``kind``: ``model``, ``heuristic`` or ``oracle`` (the
planner); ``trained_*``: the model's training counts (NaN for a baseline or a model saved
without its run configuration); ``in_grid`` / ``on_density_line``: 1 or 0; ``transfer``: 1 when
the point's N or K differs from the training scenario's (NaN when that is unknown)."""

HEATMAP_METRICS = ("mean_aoi", "episode_return")
"""The metrics of a method's heat map, one panel each."""

LINE_FIGURE = "aoi_vs_uavs.png"
"""The line plot of mean AoI against N along the density line."""

CSV_NAME = "transfer.csv"
TABLE_NAME = "table.md"


def parse_counts(text: str, what: str) -> tuple[int, ...]:
    """A comma-separated list of counts >= 1, e.g. ``"2,3,5"``, sorted and without repeats.

    :param text: the list as given on the command line.
    :param what: the argument, to start the messages (``"--num-uavs"``).
    :raises ValueError: the list is empty, holds a non-integer or a count below 1.
    """
    items = [item.strip() for item in text.split(",") if item.strip()]
    if not items:
        raise ValueError(f"{what}: give at least one count, e.g. {what} 3,5,8")
    counts = []
    for item in items:
        if not re.fullmatch(r"[+-]?\d+", item):
            raise ValueError(f"{what}: {item!r} is not an integer")
        if int(item) < 1:
            raise ValueError(f"{what}: every count must be >= 1, got {int(item)}")
        counts.append(int(item))
    return tuple(sorted(set(counts)))


def parse_area_scale(text: str | None, num_uavs_text: str) -> str | dict[int, float]:
    """``--area-scale``: ``"none"`` (the default), ``"sqrt"`` or one factor per team size, in
    the order ``--num-uavs`` gives them (``--num-uavs 8,3 --area-scale 2,1``: N = 8 gets 2).

    :param text: the argument (``None``: ``"none"``).
    :param num_uavs_text: the ``--num-uavs`` argument as given.
    :raises ValueError: neither word nor a list of positive numbers, one per team size (a team
        size given twice is refused with factors: which one would it take?).
    """
    if text is None or text.strip() in ("none", "sqrt"):
        return "none" if text is None else text.strip()
    items = [item.strip() for item in text.split(",") if item.strip()]
    try:
        factors = tuple(float(item) for item in items)
    except ValueError:
        raise ValueError(
            f"--area-scale: expected none, sqrt or comma-separated factors, got {text!r}"
        ) from None
    parse_counts(num_uavs_text, "--num-uavs")  # checked: integers >= 1
    given = [int(item) for item in num_uavs_text.split(",") if item.strip()]
    if len(factors) != len(given):
        raise ValueError(
            f"--area-scale: {len(factors)} factors for {len(given)} team sizes {given}: give "
            "one per --num-uavs entry, in its order"
        )
    if len(set(given)) != len(given):
        raise ValueError(f"--area-scale: --num-uavs {given} names a team size twice")
    if not all(math.isfinite(f) and f > 0 for f in factors):
        raise ValueError(f"--area-scale: every factor must be a number > 0, got {text!r}")
    return dict(zip(given, factors, strict=True))


def area_sides(
    base: UAVAoIConfig, num_uavs: Sequence[int], area_scale: str | Mapping[int, float] = "none"
) -> dict[int, float]:
    """The area's side (m) at each team size.

    :param base: the scenario (its ``area_size_m`` and ``num_uavs`` are the reference).
    :param num_uavs: the team sizes.
    :param area_scale: ``"none"`` (the base side everywhere), ``"sqrt"`` (side x
        ``sqrt(N / base.num_uavs)``: the area per UAV of the base scenario) or each team
        size's factor.
    """
    if area_scale == "none":
        return {n: base.area_size_m for n in num_uavs}
    if area_scale == "sqrt":
        return {n: base.area_size_m * math.sqrt(n / base.num_uavs) for n in num_uavs}
    return {n: base.area_size_m * float(area_scale[n]) for n in num_uavs}


def density_sensors(num_uavs: int, sensors_per_uav: float) -> int:
    """K on the density line at team size ``num_uavs``: ``round(sensors_per_uav * N)``, >= 1.

    :param num_uavs: the team size N.
    :param sensors_per_uav: the SNs per UAV of the line.
    """
    return max(1, round(sensors_per_uav * num_uavs))


def transfer_points(
    num_uavs: Sequence[int], num_sensors: Sequence[int], sensors_per_uav: float
) -> list[tuple[int, int, bool, bool]]:
    """Every point evaluated, ``(N, K, in_grid, on_density_line)``, sorted by N then K: the
    grid ``num_uavs x num_sensors`` and the density line (:func:`density_sensors`).

    :param num_uavs: the grid's team sizes.
    :param num_sensors: the grid's sensor counts.
    :param sensors_per_uav: the SNs per UAV of the density line.
    """
    grid = {(n, k) for n in num_uavs for k in num_sensors}
    line = {(n, density_sensors(n, sensors_per_uav)) for n in num_uavs}
    return [(n, k, (n, k) in grid, (n, k) in line) for n, k in sorted(grid | line)]


def load_methods(
    model_paths: Sequence[Path],
    heuristics: Sequence[str],
    device: str = "cpu",
    trust_model: bool = False,
) -> list[Method]:
    """The models (loaded with their recorded scenarios) and baselines of a transfer run
    (``sb3_uav.analysis.methods``; a baseline is built again for each point).

    :param model_paths: saved models; each is named by its file stem, which must be unique.
    :param heuristics: baselines by name (``sb3_uav.baselines.heuristics.HEURISTICS``).
    :param device: torch device of the models.
    :param trust_model: load the models the SB3 way, which runs code from the files
        (``--trust-model``; :func:`sb3_uav.analysis.methods.resolve_model`).
    :raises ValueError: a model cannot be loaded, two share a name, a baseline is unknown, or
        there is nothing to evaluate.
    """
    unknown = [name for name in heuristics if name not in HEURISTICS]
    if unknown:
        raise ValueError(f"--heuristics: unknown {unknown}; choose from {sorted(HEURISTICS)}")
    methods: list[Method] = []
    for path in model_paths:
        try:
            methods.append(resolve_model(path, device=device, trust_model=trust_model))
        except (ValueError, OSError) as error:
            raise ValueError(f"--model {path}: cannot load it: {error}") from None
    methods.extend(resolve_heuristic(name) for name in heuristics)
    names = [method.label for method in methods]
    repeated = sorted({name for name in names if names.count(name) > 1})
    if repeated:
        raise ValueError(f"two methods share the name {repeated}: rename the model files")
    if not methods:
        raise ValueError("nothing to evaluate: give --model or --heuristics")
    return methods


def run_transfer(
    methods: Sequence[Method],
    base: UAVAoIConfig,
    num_uavs: Sequence[int],
    num_sensors: Sequence[int],
    area_scale: str | Mapping[int, float] = "none",
    sensors_per_uav: float | None = None,
    n_episodes: int = 100,
    seed: int = 0,
    progress_bar: bool = False,
) -> tuple[list[dict[str, Any]], list[str]]:
    """Evaluate every method at every point of :func:`transfer_points`: ``(rows, notes)``.

    Every model is checked at every point first, once (:meth:`Method.check`), so a model that
    cannot read some point's observations fails before anything runs.

    :param methods: the methods (:func:`load_methods`).
    :param base: the scenario whose ``num_uavs``, ``num_sensors`` and ``area_size_m`` each point
        replaces (``reward_mode`` becomes ``"team"``: it does not change the evaluation).
    :param num_uavs: the grid's team sizes (each >= 1).
    :param num_sensors: the grid's sensor counts (each >= 1).
    :param area_scale: see :func:`area_sides`.
    :param sensors_per_uav: the density line's SNs per UAV (default: ``base``'s K / N).
    :param n_episodes: held-out episodes per method and point.
    :param seed: evaluation seed: every method meets the same layouts at a point.
    :param progress_bar: show a tqdm bar over the (method, point) evaluations.
    :return: the rows (:data:`COLUMNS`) and notices for the reader (one per model whose
        evaluations include transfers, and one per model trained on another scenario than
        ``base`` in more than N, K, the area and the reward mode).
    :raises ValueError: an empty grid, a count below 1, or a model that cannot read a point.
    """
    for what, counts in (("num_uavs", num_uavs), ("num_sensors", num_sensors)):
        if not counts or any(int(count) < 1 for count in counts):
            raise ValueError(f"{what} must be a non-empty list of counts >= 1, got {counts}")
    if sensors_per_uav is None:
        sensors_per_uav = base.num_sensors / base.num_uavs
    if not sensors_per_uav > 0:
        raise ValueError(f"sensors_per_uav must be > 0, got {sensors_per_uav}")
    sides = area_sides(base, num_uavs, area_scale)
    base = base.replace(reward_mode="team")
    points = [
        (n, k, in_grid, on_line, base.replace(num_uavs=n, num_sensors=k, area_size_m=sides[n]))
        for n, k, in_grid, on_line in transfer_points(num_uavs, num_sensors, sensors_per_uav)
    ]
    notes: list[str] = []
    checks: list[list[ModelCheck | None]] = []
    for method in methods:
        method_notes, method_checks = _check(method, base, points)
        notes.extend(method_notes)
        checks.append(method_checks)
    rows = []
    bar = progress(total=len(methods) * len(points), disable=not progress_bar, desc="transfer")
    with bar:
        for method, method_checks in zip(methods, checks, strict=True):
            trained = method.trained_config
            for (n, k, in_grid, on_line, config), check in zip(points, method_checks, strict=True):
                bar.set_postfix_str(f"{method.label} N={n} K={k}")
                start = time.perf_counter()
                result = evaluate_on_heldout(
                    method.policy_for(config, seed),
                    config,
                    n_episodes=n_episodes,
                    seed=seed,
                    trained_config=trained,
                    model_check=check,
                )
                summary = result.summary()
                rows.append(
                    {
                        "method": method.label,
                        "kind": method.kind,
                        "algo": method.algo,
                        "trained_num_uavs": math.nan if trained is None else trained.num_uavs,
                        "trained_num_sensors": (
                            math.nan if trained is None else trained.num_sensors
                        ),
                        "num_uavs": n,
                        "num_sensors": k,
                        "area_size_m": config.area_size_m,
                        "in_grid": int(in_grid),
                        "on_density_line": int(on_line),
                        "transfer": (
                            math.nan
                            if trained is None
                            else int((n, k) != (trained.num_uavs, trained.num_sensors))
                        ),
                        "episodes": n_episodes,
                        "seed": seed,
                        **{
                            name: value
                            for metric in METRICS
                            for name, value in (
                                (metric, summary[metric]["mean"]),
                                (f"{metric}_ci95", summary[metric]["ci95"]),
                            )
                        },
                        "eval_seconds": time.perf_counter() - start,
                    }
                )
                bar.update(1)
    return rows, notes


# Fields a point replaces, and the reward mode, which evaluation does not read.
_POINT_FIELDS = ("num_uavs", "num_sensors", "area_size_m", "reward_mode")


def _check(
    method: Method, base: UAVAoIConfig, points: list[tuple]
) -> tuple[list[str], list[ModelCheck | None]]:
    """Check a model at every point (ValueError naming the point): its notices and each
    point's check (None for a baseline, checked as it is built at each point)."""
    if not method.is_model:
        return [], [None] * len(points)
    transfers: list[str] = []
    checks: list[ModelCheck | None] = []
    for n, k, _, _, config in points:
        try:
            check = method.check(config)
        except ValueError as error:
            raise ValueError(
                f"model {method.label} ({method.algo}) cannot be evaluated at N={n}, K={k}: {error}"
            ) from None
        checks.append(check)
        transfers.extend(check.notes)
    notes = []
    trained = method.trained_config
    if trained is None:
        notes.append(
            f"model {method.label}: no run configuration beside it, so its training N and K are "
            "unknown; its rows' transfer column is empty"
        )
    elif transfers:
        notes.append(
            f"model {method.label} ({method.algo}): trained with N={trained.num_uavs}, "
            f"K={trained.num_sensors}: {len(transfers)} of its {len(points)} points are "
            "transfer evaluations (the transfer column)"
        )
    if trained is not None:
        changed = [
            f"{name}={getattr(trained, name)} (here {getattr(base, name)})"
            for name in trained.to_dict()
            if name not in _POINT_FIELDS and getattr(trained, name) != getattr(base, name)
        ]
        if changed:
            notes.append(
                f"model {method.label} was trained on another scenario ({', '.join(changed)}) "
                "and is evaluated on the common one"
            )
    return notes, checks


def markdown_table(rows: Sequence[dict[str, Any]]) -> str:
    """A Markdown table of the rows: one line per method x N x K, mean ± 95% CI half-width.

    :param rows: rows of :func:`run_transfer` (or ``transfer.csv``).
    """
    from sb3_uav.analysis.plot_data import with_ci

    metrics = ("mean_aoi", "mean_energy", "collisions", "episode_return")
    lines = [
        "| method | trained N, K | N | K | area (m) | "
        + " | ".join(METRICS[m] for m in metrics)
        + " |",
        "|" + " --- |" * (5 + len(metrics)),
    ]
    for row in rows:
        trained = (
            "-"
            if _is_nan(row["trained_num_uavs"])
            else f"{int(row['trained_num_uavs'])}, {int(row['trained_num_sensors'])}"
        )
        cells = [
            f"{row['method']}{' (oracle)' if row['kind'] == 'oracle' else ''}",
            trained,
            str(int(row["num_uavs"])),
            str(int(row["num_sensors"])),
            f"{float(row['area_size_m']):.4g}",
            *(with_ci(float(row[m]), float(row[f"{m}_ci95"])) for m in metrics),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _is_nan(value: Any) -> bool:
    return isinstance(value, float) and math.isnan(value)


def write_report(rows: Sequence[dict[str, Any]], out: str | Path) -> list[Path]:
    """Write ``transfer.csv``, ``table.md``, a heat map per method and the line plot into ``out``.

    :param rows: rows of :func:`run_transfer`.
    :param out: the output folder (created if missing).
    :return: the files written.
    """
    from sb3_uav.analysis import plot_data, plots
    from sb3_uav.files import write_csv, write_text_atomic, write_with

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = [out / CSV_NAME, out / TABLE_NAME]
    write_csv(written[0], list(rows), COLUMNS)
    write_text_atomic(written[1], markdown_table(rows))
    figures = {
        out / f"heatmap_{_file_name(method)}.png": plots.plot_transfer_heatmap(
            rows, method, HEATMAP_METRICS
        )
        for method in plot_data.method_order(rows)
    }
    figures[out / LINE_FIGURE] = plots.plot_transfer_lines(rows)
    for path, figure in figures.items():
        write_with(path, functools.partial(figure.savefig, dpi=120))
        written.append(path)
    return written


def _file_name(method: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", method)


def earlier_outputs(out: Path) -> list[Path]:
    """The files of an earlier transfer in the folder ``out`` (its tables and figures)."""
    if not out.is_dir():
        return []
    names = (CSV_NAME, TABLE_NAME, LINE_FIGURE)
    found = [out / name for name in names if (out / name).is_file()]
    return found + sorted(p for p in out.glob("heatmap_*.png") if p.is_file())


def run(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """Run ``sb3-uav transfer`` with parsed arguments; return the exit code.

    The scenario is the first model's recorded training scenario (the defaults without one),
    changed by ``--config``/``--set``/``--aoi-weight``; each point replaces its N, K and area.

    :param args: the parsed arguments (``sb3_uav.cli.commands``).
    :param parser: the subcommand's parser (usage errors end through ``parser.error``).
    """
    from sb3_uav.cli_args import check_device, config_from_args, model_file_problem

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        # Checked first: the evaluations take minutes, the refusal none.
        parser.error(f"--out {out} is a file: name a folder for the tables and figures")
    earlier = earlier_outputs(out)
    if earlier and not args.overwrite:
        parser.error(
            f"--out {out} holds an earlier transfer ({', '.join(p.name for p in earlier[:3])}"
            f"{', ...' if len(earlier) > 3 else ''}): give --overwrite to replace it (its "
            "tables and figures are removed first), or name another folder"
        )
    try:
        args.device = check_device(args.device)
    except ValueError as error:
        parser.error(f"--device: {error}")
    for path in args.model:
        problem = model_file_problem(path)
        if problem:
            # The form of load_methods' refusals (below), before any model is loaded.
            parser.error(f"--model {path}: cannot load it: {problem}")
    try:
        num_uavs = parse_counts(args.num_uavs, "--num-uavs")
        num_sensors = parse_counts(args.num_sensors, "--num-sensors")
        area_scale = parse_area_scale(args.area_scale, args.num_uavs)
        names = [] if args.heuristics.strip() == "none" else args.heuristics.split(",")
        heuristics = [name.strip() for name in names if name.strip()]
        methods = load_methods(
            args.model, heuristics, device=args.device, trust_model=args.trust_model
        )
    except ValueError as error:
        parser.error(str(error))
    trained = next((m.trained_config for m in methods if m.trained_config is not None), None)
    base = config_from_args(args, parser, base=trained)
    try:
        rows, notes = run_transfer(
            methods,
            base,
            num_uavs,
            num_sensors,
            area_scale=area_scale,
            sensors_per_uav=args.sensors_per_uav,
            n_episodes=args.episodes,
            seed=args.seed,
            progress_bar=not args.no_progress,
        )
    except ValueError as error:
        parser.error(str(error))
    for note in notes:
        print(f"note: {note}")
    added = sorted({(row["num_uavs"], row["num_sensors"]) for row in rows if not row["in_grid"]})
    if added:
        density = args.sensors_per_uav or base.num_sensors / base.num_uavs
        print(
            f"note: {len(added)} point{'s' if len(added) > 1 else ''} beyond the --num-uavs x "
            "--num-sensors grid lie on the "
            f"density line (K = round({density:g} N), --sensors-per-uav): "
            + ", ".join(f"N={n}, K={k}" for n, k in added)
        )
    for path in earlier_outputs(out):
        # --overwrite: no old heat map of a method left beside the new tables.
        path.unlink()
    written = write_report(rows, args.out)
    print(f"evaluated {len(methods)} methods at {len(rows) // len(methods)} points: ", end="")
    print(", ".join(str(path) for path in written))
    return 0
