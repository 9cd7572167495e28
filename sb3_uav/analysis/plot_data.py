"""The numbers behind the benchmark's figures: seed aggregates, Pareto fronts, hypervolumes
and learning curves (:mod:`sb3_uav.analysis.plots` draws them).

Both objectives, mean AoI and mean energy, are minimised. ``non_dominated`` marks each
method's Pareto-optimal points over the lambda grid and ``hypervolume_2d`` measures the area
they dominate. Hypervolumes are computed in normalised objective space (``objective_bounds``):

- the *ideal* corner is the best value each objective can take on its own: a mean AoI of
  1 slot (every SN served every slot) and the energy ``C_min / C_max`` of hovering;
- the *worst* corner is the worst value each can take: the mean AoI ``1 + (T + 1) / 2`` of
  an episode in which no SN is ever served (the AoI after slot t is ``1 + t``) and the
  energy 1 of flying at full speed every slot.

Each objective is mapped linearly so that the ideal is 0 and the worst value 1. The common
reference point is ``(1 + REFERENCE_MARGIN, 1 + REFERENCE_MARGIN)`` in these units, 10% of
the range beyond the worst corner, so that a point *on* the worst boundary still counts: the
greedy baseline flies at full speed, energy exactly 1, and would otherwise score zero
whatever its AoI. A front's normalised hypervolume is the area it dominates divided by the
area of the box ``[0, reference]``, so it lies in [0, 1] and compares across methods and
runs of the same scenario. It is Pareto-compliant (a method whose points another method's
front dominates scores lower), but no ranking by AoI: ``aoi_per_energy`` weighs 0.01 C_max
of energy as 1.21 slots of AoI, so a policy that hovers near C_min scores high whatever its AoI
(``hypervolume_inversions`` lists such pairs; docs/benchmark.md).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from sb3_uav.envs.config import UAVAoIConfig
from sb3_uav.evaluation import confidence_half_width

REFERENCE_MARGIN = 0.1
"""How far beyond the worst corner the hypervolume's reference point lies, in units of each
objective's range (ideal to worst)."""


Row = dict[str, Any]


def non_dominated(points: np.ndarray) -> np.ndarray:
    """Boolean mask of the points no other point dominates (both objectives minimised).

    Point j dominates point i when it is no worse in every objective and strictly better in
    at least one; equal points do not dominate each other, so duplicates of a Pareto-optimal
    point are all kept.

    :param points: ``(n, d)`` objective values.
    """
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2:
        raise ValueError(f"points must be an array (n, d), got shape {points.shape}")
    no_worse = (points[:, None, :] <= points[None, :, :]).all(axis=-1)
    better = (points[:, None, :] < points[None, :, :]).any(axis=-1)
    dominates = no_worse & better  # dominates[j, i]: j dominates i
    return ~np.any(dominates, axis=0)


def hypervolume_2d(points: np.ndarray, reference: Sequence[float]) -> float:
    """Area dominated by ``points`` and bounded by ``reference`` (both objectives minimised).

    Points not strictly better than the reference in both objectives add nothing. The
    non-dominated points, sorted by the first objective, cut the region into rectangles:
    ``sum_i (x_{i+1} - x_i) * (ref_y - y_i)`` with ``x_{n+1} = ref_x``.

    :param points: ``(n, 2)`` objective values (any order, dominated points allowed).
    :param reference: the reference point ``(ref_x, ref_y)``.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    ref = np.asarray(reference, dtype=np.float64)
    if ref.shape != (2,) or not np.isfinite(ref).all():
        raise ValueError(f"reference must be two finite numbers, got {reference!r}")
    points = points[np.isfinite(points).all(axis=1) & (points < ref).all(axis=1)]
    if points.size == 0:
        return 0.0
    front = np.unique(points[non_dominated(points)], axis=0)  # sorted by x, then y
    next_x = np.append(front[1:, 0], ref[0])
    return float(np.sum((next_x - front[:, 0]) * (ref[1] - front[:, 1])))


def objective_bounds(config: UAVAoIConfig) -> tuple[np.ndarray, np.ndarray]:
    """``(ideal, worst)`` of (mean AoI in slots, mean energy C/C_max) for ``config``.

    See the module docstring: ideal ``(1, C_min / C_max)``, worst ``(1 + (T + 1) / 2, 1)``.

    :param config: the scenario evaluated.
    """
    ideal = np.array([1.0, config.min_energy_fraction])
    worst = np.array([1.0 + (config.episode_length + 1) / 2.0, 1.0])
    return ideal, worst


def hypervolume_reference(config: UAVAoIConfig) -> np.ndarray:
    """The common reference point in objective units: worst + margin * (worst - ideal)."""
    ideal, worst = objective_bounds(config)
    return worst + REFERENCE_MARGIN * (worst - ideal)


def normalised_objectives(points: np.ndarray, config: UAVAoIConfig) -> np.ndarray:
    """``(n, 2)`` (mean AoI, mean energy) mapped so the ideal is 0 and the worst corner 1."""
    ideal, worst = objective_bounds(config)
    return (np.asarray(points, dtype=np.float64) - ideal) / (worst - ideal)


def normalised_hypervolume(points: np.ndarray, config: UAVAoIConfig) -> float:
    """Hypervolume of (mean AoI, mean energy) points in normalised units over the area of
    the box ``[0, reference]``: in [0, 1]."""
    reference = 1.0 + REFERENCE_MARGIN
    area = hypervolume_2d(normalised_objectives(points, config), (reference, reference))
    return area / reference**2


def aggregate(episodes: Iterable[Row]) -> list[Row]:
    """Per method and lambda, the evaluation aggregated over training seeds.

    Every method is evaluated on the same held-out layouts, so each layout's value is first
    averaged over the seeds; ``<metric>`` is the mean of those per-layout values and
    ``<metric>_ci95`` the half-width of their 95% Student-t CI (variation over layouts).
    ``<metric>_seed_ci95`` is the 95% CI over the seeds' own means (variation over training
    seeds; NaN with one seed).

    :param episodes: rows with ``method``, ``aoi_weight``, ``seed``, ``episode`` and one
        column per metric (the benchmark's ``episodes.csv``).
    """
    groups: dict[tuple[str, float], dict[int, list[Row]]] = {}
    for row in episodes:
        key = (row["method"], float(row["aoi_weight"]))
        groups.setdefault(key, {}).setdefault(int(row["seed"]), []).append(row)
    metrics = ("mean_aoi", "mean_energy", "collisions", "episode_return", "served")
    aggregated = []
    for (method, aoi_weight), by_seed in groups.items():
        seeds = sorted(by_seed)
        values = {}
        for metric in metrics:
            per_seed = []
            for seed in seeds:
                rows = sorted(by_seed[seed], key=lambda row: int(row["episode"]))
                per_seed.append([float(row[metric]) for row in rows])
            lengths = {len(values) for values in per_seed}
            if len(lengths) != 1:
                raise ValueError(
                    f"{method} at aoi_weight={aoi_weight}: the seeds were evaluated on "
                    f"different numbers of layouts {sorted(lengths)}"
                )
            matrix = np.array(per_seed)  # (seeds, layouts)
            per_layout = matrix.mean(axis=0)
            values[metric] = float(per_layout.mean())
            values[f"{metric}_ci95"] = confidence_half_width(per_layout)
            values[f"{metric}_seed_ci95"] = confidence_half_width(matrix.mean(axis=1))
        aggregated.append(
            {"method": method, "aoi_weight": aoi_weight, "n_seeds": len(seeds), **values}
        )
    return aggregated


def method_order(rows: Iterable[Row], preferred: Sequence[str] = ()) -> list[str]:
    """Methods in ``rows``: those in ``preferred`` first in its order, then first-seen order."""
    seen = list(dict.fromkeys(row["method"] for row in rows))
    return [m for m in preferred if m in seen] + [m for m in seen if m not in preferred]


def hypervolumes(
    aggregated: Iterable[Row], config: UAVAoIConfig, per_seed: Iterable[Row] = ()
) -> list[Row]:
    """Per method: the normalised hypervolume of its seed-averaged front and its front's lambdas.

    With ``per_seed`` (the benchmark's ``results.csv`` rows, one per method x lambda x seed)
    it also gives the hypervolume of each seed's own front, their mean and 95% CI.

    :param aggregated: rows of :func:`aggregate`.
    :param config: the scenario (for the normalisation, :func:`objective_bounds`).
    :param per_seed: rows with ``method``, ``aoi_weight``, ``seed``, ``mean_aoi``,
        ``mean_energy``.
    """
    aggregated = list(aggregated)
    per_seed = list(per_seed)
    out = []
    for method in method_order(aggregated):
        rows = sorted(
            (r for r in aggregated if r["method"] == method), key=lambda r: r["aoi_weight"]
        )
        points = np.array([[r["mean_aoi"], r["mean_energy"]] for r in rows])
        mask = non_dominated(points)
        seed_values = []
        for seed in sorted({int(r["seed"]) for r in per_seed if r["method"] == method}):
            seed_points = [
                [float(r["mean_aoi"]), float(r["mean_energy"])]
                for r in per_seed
                if r["method"] == method and int(r["seed"]) == seed
            ]
            seed_values.append(normalised_hypervolume(np.array(seed_points), config))
        out.append(
            {
                "method": method,
                "hypervolume": normalised_hypervolume(points, config),
                "front_aoi_weights": [
                    r["aoi_weight"] for r, keep in zip(rows, mask, strict=True) if keep
                ],
                "seed_hypervolumes": seed_values,
                "seed_mean": float(np.mean(seed_values)) if seed_values else math.nan,
                "seed_ci95": confidence_half_width(np.array(seed_values)),
            }
        )
    return out


def aoi_per_energy(config: UAVAoIConfig) -> float:
    """Slots of mean AoI that the hypervolume weighs as much as one C_max of mean energy:
    the ratio of the two objectives' ranges (:func:`objective_bounds`). With the paper's
    T = 25 and C_min / C_max = 0.893, 0.01 C_max of energy counts as 1.21 slots of AoI.

    :param config: the scenario evaluated.
    """
    ideal, worst = objective_bounds(config)
    return float((worst[0] - ideal[0]) / (worst[1] - ideal[1]))


def hypervolume_inversions(volumes: Iterable[Row], aggregated: Iterable[Row]) -> list[Row]:
    """The methods that score a higher hypervolume than others whose AoI is better.

    The hypervolume is Pareto-compliant: a method whose every point another method's front
    dominates scores lower than it. So when A scores above B although B reaches a lower mean
    AoI than any point of A, A's front reaches a lower energy: neither dominates the other,
    and the measure weighs A's energy more (:func:`aoi_per_energy`), as it does for a policy
    that hovers near C_min (a collapsed learner) with a poor AoI.

    :param volumes: rows of :func:`hypervolumes`.
    :param aggregated: rows of :func:`aggregate` (the points of those fronts).
    :return: one row per such A, highest hypervolume first: ``method``, ``hypervolume``,
        ``best_aoi`` (its lowest mean AoI), ``lowest_energy`` and ``above``, the rows of the
        Bs it scores above (the same keys but ``above``).
    """
    aggregated = list(aggregated)
    ranked = []
    for volume in volumes:
        points = [r for r in aggregated if r["method"] == volume["method"]]
        ranked.append(
            {
                "method": volume["method"],
                "hypervolume": float(volume["hypervolume"]),
                "best_aoi": min(float(r["mean_aoi"]) for r in points),
                "lowest_energy": min(float(r["mean_energy"]) for r in points),
            }
        )
    ranked.sort(key=lambda row: -row["hypervolume"])
    out = []
    for index, row in enumerate(ranked):
        above = [
            lower
            for lower in ranked[index + 1 :]
            if lower["hypervolume"] < row["hypervolume"] and lower["best_aoi"] < row["best_aoi"]
        ]
        if above:
            out.append({**row, "above": above})
    return out


_SAME_POINT_EPISODES = 2.0
"""Evaluation points of different seeds at most this far apart (in episodes, or 0.1%) are one
point, and so are those nearer than half the evaluation spacing (see :func:`learning_curve`)."""


def learning_curve(rows: Iterable[Row], method: str, metric: str) -> dict[str, np.ndarray]:
    """One method's learning curve of ``metric``, one entry per evaluation point.

    Points are grouped by training episodes: the same for every seed of a run, up to an
    offset for a resumed run (a vector step or two off the grid, or, for a run resumed from a
    checkpoint between two evaluations, its evaluations shifted by up to the checkpoint's
    distance from the grid). Points of different seeds nearer than half the median spacing
    of one seed's evaluations (or than 2 episodes or 0.1%) are one point. ``mean`` is the mean over
    the seeds; ``band`` the half-width of the 95% Student-t CI over the seeds with several
    seeds, else the evaluation's own ``<metric>_ci95`` over its layouts (0 where NaN);
    ``cpu_seconds`` the mean over the seeds of their finite CPU times (NaN if none);
    ``n_seeds`` the number of seeds at the point.

    :param rows: ``curves.csv`` rows at one lambda.
    :param method: the learner.
    :param metric: a metric column, e.g. ``mean_aoi``.
    """
    mine = sorted((r for r in rows if r["method"] == method), key=lambda r: float(r["episodes"]))
    gaps = [
        later - earlier
        for seed in {r["seed"] for r in mine}
        for earlier, later in itertools.pairwise(
            float(r["episodes"]) for r in mine if r["seed"] == seed
        )
        if later > earlier
    ]
    half_spacing = 0.5 * float(np.median(gaps)) if gaps else 0.0
    groups: list[list[Row]] = []
    for row in mine:
        x = float(row["episodes"])
        tolerance = max(_SAME_POINT_EPISODES, 1e-3 * x, half_spacing)
        same = groups and x - float(groups[-1][0]["episodes"]) <= tolerance
        if same and row["seed"] not in {r["seed"] for r in groups[-1]}:
            groups[-1].append(row)
        else:
            groups.append([row])
    episodes = [float(np.mean([float(r["episodes"]) for r in group])) for group in groups]
    mean, band, cpu, n_seeds = [], [], [], []
    for points in groups:
        values = np.array([float(r[metric]) for r in points])
        mean.append(float(values.mean()))
        if len(points) > 1:
            band.append(confidence_half_width(values))
        else:
            band.append(float(points[0][f"{metric}_ci95"]))
        seconds = np.array([float(r.get("cpu_seconds", math.nan)) for r in points])
        seconds = seconds[np.isfinite(seconds)]
        cpu.append(float(seconds.mean()) if seconds.size else math.nan)
        n_seeds.append(len(points))
    return {
        "episodes": np.array(episodes, dtype=np.float64),
        "mean": np.array(mean, dtype=np.float64),
        "band": np.nan_to_num(np.array(band, dtype=np.float64)),
        "cpu_seconds": np.array(cpu, dtype=np.float64),
        "n_seeds": np.array(n_seeds, dtype=np.int64),
    }


def with_ci(mean: float, half_width: float) -> str:
    """``mean ± half-width`` for tables (the mean alone when the CI is undefined, NaN).

    :param mean: a mean.
    :param half_width: its 95% CI half-width.
    """
    if math.isnan(half_width):
        return number_text(mean)
    # Round-off of a constant sample (e.g. greedy's full-speed energy) is shown as 0.
    half_width = 0.0 if half_width <= 1e-9 * max(1.0, abs(mean)) else half_width
    return f"{mean:.4g} ± {half_width:.2g}"


def number_text(value: float) -> str:
    """A table cell of one number (``n/a`` for NaN)."""
    return "n/a" if math.isnan(value) else f"{value:.4g}"
