"""The benchmark's figures and the Pareto arithmetic behind them.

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
runs of the same scenario.

Figures (each function returns a ``matplotlib.figure.Figure``, made without pyplot so a
long benchmark never accumulates open figures):

- ``plot_learning_curves``: Fig. 3 of the paper, held-out mean AoI and propulsion power
  against training episodes at one lambda;
- ``plot_pareto``: Fig. 4, mean AoI against mean energy over the lambda grid, 95% CI error
  bars, non-dominated points filled and joined;
- ``plot_hypervolume``: one bar per method, the hypervolume of its front.

Rows are plain dicts as read from the benchmark's CSV files (``sb3_uav.benchmark``).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from envs.config import UAVAoIConfig
from sb3_uav.evaluation import confidence_half_width

FIG3_METHODS = ("ddpg", "maddpg", "cadtc-nosc", "cadtc")
"""The learners of the paper's Fig. 3, in its order."""

METHOD_COLORS = {
    "cadtc": "tab:red",
    "cadtc-nosc": "tab:orange",
    "ddpg": "tab:blue",
    "td3": "tab:cyan",
    "maddpg": "tab:green",
    "matd3": "tab:olive",
    "random": "tab:gray",
    "greedy": "tab:purple",
    "auction": "tab:brown",
}
REFERENCE_MARGIN = 0.1
"""How far beyond the worst corner the hypervolume's reference point lies, in units of each
objective's range (ideal to worst)."""

_MARKERS = ("o", "s", "^", "D", "v", "P", "X", "<", ">", "*")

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
    return ~dominates.any(axis=0)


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


def plot_learning_curves(
    curves: Iterable[Row],
    aoi_weight: float = 0.5,
    methods: Sequence[str] = FIG3_METHODS,
    fig: Figure | None = None,
) -> Figure:
    """Fig. 3: held-out mean AoI and propulsion power against training episodes.

    One line per method, the mean over seeds of each evaluation point. The band is the 95%
    CI over the seeds with several seeds, else the evaluation's own 95% CI over its layouts.

    :param curves: the benchmark's ``curves.csv`` rows (``method``, ``aoi_weight``, ``seed``,
        ``episodes``, ``mean_aoi``, ``mean_aoi_ci95``, ``power_w``, ``power_w_ci95``).
    :param aoi_weight: the lambda drawn (the paper's Fig. 3 uses 0.5).
    :param methods: the learners drawn, where present.
    :param fig: a figure to draw into (default: a new one).
    """
    rows = [r for r in curves if math.isclose(float(r["aoi_weight"]), aoi_weight, abs_tol=1e-9)]
    fig = fig if fig is not None else Figure(figsize=(10, 4), layout="constrained")
    axes = fig.subplots(1, 2)
    panels = (("mean_aoi", "held-out mean AoI (slots)"), ("power_w", "propulsion power (W)"))
    drawn = [m for m in methods if any(r["method"] == m for r in rows)]
    for ax, (metric, label) in zip(axes, panels, strict=True):
        for index, method in enumerate(drawn):
            x, mean, band = _curve(rows, method, metric)
            color = METHOD_COLORS.get(method, f"C{index}")
            ax.plot(x, mean, color=color, marker=".", label=method)
            ax.fill_between(x, mean - band, mean + band, color=color, alpha=0.2, linewidth=0)
        ax.set_xlabel("training episodes")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    if drawn:
        axes[0].legend()
    else:
        for ax in axes:
            ax.text(
                0.5, 0.5, "no learning curves at this lambda", ha="center", transform=ax.transAxes
            )
    fig.suptitle(f"Learning curves at λ = {aoi_weight:g} (held-out layouts)")
    return fig


def _curve(rows: list[Row], method: str, metric: str) -> tuple[np.ndarray, ...]:
    by_x: dict[float, list[Row]] = {}
    for row in rows:
        if row["method"] == method:
            by_x.setdefault(float(row["episodes"]), []).append(row)
    x = np.array(sorted(by_x))
    mean = np.array([np.mean([float(r[metric]) for r in by_x[v]]) for v in x])
    band = []
    for v in x:
        points = by_x[v]
        if len(points) > 1:
            band.append(confidence_half_width(np.array([float(r[metric]) for r in points])))
        else:
            band.append(float(points[0][f"{metric}_ci95"]))
    return x, mean, np.nan_to_num(np.array(band))


def plot_pareto(
    aggregated: Iterable[Row],
    methods: Sequence[str] | None = None,
    fig: Figure | None = None,
) -> Figure:
    """Fig. 4: mean AoI against mean energy over the lambda grid, one series per method.

    Error bars are the 95% CIs over the held-out layouts (``<metric>_ci95`` of
    :func:`aggregate`). Each method's non-dominated points are filled and joined by its front;
    dominated points are hollow.

    :param aggregated: rows of :func:`aggregate`.
    :param methods: the methods drawn (default: all, in first-seen order).
    :param fig: a figure to draw into (default: a new one).
    """
    aggregated = list(aggregated)
    methods = method_order(aggregated) if methods is None else list(methods)
    fig = fig if fig is not None else Figure(figsize=(7.5, 5.5), layout="constrained")
    ax = fig.subplots()
    for index, method in enumerate(methods):
        rows = sorted(
            (r for r in aggregated if r["method"] == method), key=lambda r: r["aoi_weight"]
        )
        if not rows:
            continue
        color = METHOD_COLORS.get(method, f"C{index}")
        marker = _MARKERS[index % len(_MARKERS)]
        energy = np.array([r["mean_energy"] for r in rows])
        aoi = np.array([r["mean_aoi"] for r in rows])
        mask = non_dominated(np.column_stack([aoi, energy]))
        ax.errorbar(
            energy,
            aoi,
            xerr=np.nan_to_num([r["mean_energy_ci95"] for r in rows]),
            yerr=np.nan_to_num([r["mean_aoi_ci95"] for r in rows]),
            fmt="none",
            ecolor=color,
            alpha=0.6,
            capsize=2,
        )
        ax.scatter(energy[~mask], aoi[~mask], marker=marker, facecolors="none", edgecolors=color)
        order = np.argsort(energy[mask])
        ax.plot(
            energy[mask][order],
            aoi[mask][order],
            color=color,
            marker=marker,
            label=f"{method} ({int(mask.sum())}/{len(rows)} non-dominated)",
        )
    ax.set_xlabel("mean energy per UAV-slot (C / C_max)")
    ax.set_ylabel("mean AoI (slots)")
    ax.set_title("AoI / energy trade-off over λ (held-out layouts, 95% CI)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    return fig


def plot_hypervolume(volumes: Iterable[Row], fig: Figure | None = None) -> Figure:
    """One bar per method: the normalised hypervolume of its seed-averaged front.

    With several seeds each seed's own hypervolume is a dot and the error bar the 95% CI over
    the seeds. The reference point is :func:`hypervolume_reference`.

    :param volumes: rows of :func:`hypervolumes`.
    :param fig: a figure to draw into (default: a new one).
    """
    volumes = list(volumes)
    fig = fig if fig is not None else Figure(figsize=(8, 4.5), layout="constrained")
    ax = fig.subplots()
    x = np.arange(len(volumes))
    heights = [v["hypervolume"] for v in volumes]
    colors = [METHOD_COLORS.get(v["method"], f"C{i}") for i, v in enumerate(volumes)]
    ax.bar(x, heights, color=colors, alpha=0.8)
    for i, volume in enumerate(volumes):
        seeds = volume["seed_hypervolumes"]
        if len(seeds) > 1:
            ax.scatter(np.full(len(seeds), i), seeds, color="black", s=10, zorder=3)
            ax.errorbar(i, volume["seed_mean"], yerr=volume["seed_ci95"], color="black", capsize=4)
        ax.text(i, volume["hypervolume"], f"{volume['hypervolume']:.3f}", ha="center", va="bottom")
    ax.set_xticks(x, [v["method"] for v in volumes], rotation=30, ha="right")
    ax.set_ylabel("normalised hypervolume (higher is better)")
    ax.set_title(
        "Hypervolume of each method's AoI/energy front\n"
        f"(normalised objectives; reference point {REFERENCE_MARGIN:.0%} beyond the worst corner)",
        fontsize="medium",
    )
    ax.grid(axis="y", alpha=0.3)
    return fig
