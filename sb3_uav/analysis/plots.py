"""The benchmark's and ``transfer``'s figures (the numbers behind them:
:mod:`sb3_uav.analysis.plot_data`).

Figures (each function returns a ``matplotlib.figure.Figure``, made without pyplot so a
long benchmark never accumulates open figures):

- ``plot_learning_curves``: Fig. 3 of the paper, held-out mean AoI and mean energy
  (C / C_max, the unit of Fig. 4 and the tables) against training episodes and against CPU
  time at one lambda, mean and 95% CI over the seeds;
- ``plot_pareto``: Fig. 4, mean AoI against mean energy over the lambda grid, 95% CI error
  bars, each point labelled with its lambda, non-dominated points filled and joined,
  dominated ones hollow;
- ``plot_hypervolume``: one bar per method, the hypervolume of its front.
- ``plot_transfer_heatmap`` / ``plot_transfer_lines``: ``sb3-uav transfer``'s figures, a
  method's metrics against team size x sensor count and mean AoI against team size along
  the density line (:mod:`sb3_uav.analysis.transfer`).

Rows are plain dicts as read from the benchmark's CSV files (``sb3_uav.benchmark``) or
written to ``transfer.csv``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np
from matplotlib.figure import Figure

from sb3_uav.analysis.plot_data import (
    REFERENCE_MARGIN,
    Row,
    learning_curve,
    method_order,
    non_dominated,
)
from sb3_uav.evaluation import METRICS

FIG3_METHODS = ("ddpg", "maddpg", "cadtc-nosc", "cadtc")
"""The learners of the paper's Fig. 3, in its order."""

METHOD_COLORS = {
    "cadtc": "tab:red",
    "cadtc-nosc": "tab:orange",
    "ddpg": "tab:blue",
    "td3": "tab:cyan",
    "tqc": "steelblue",
    "maddpg": "tab:green",
    "matd3": "tab:olive",
    "random": "tab:gray",
    "greedy": "tab:purple",
    "auction": "tab:brown",
    "auction-joint": "goldenrod",
    "auction-local": "tab:pink",
    "planner": "black",
    "planner-local": "dimgray",
    "planner-local-bits": "slategray",
    "ippo": "magenta",
    "mappo": "teal",
    "ippo-targets": "hotpink",
    "mappo-targets": "darkcyan",
    "cadtc-ppo-targets": "firebrick",
}
"""One colour per method, never shared (:func:`method_color`)."""

_SPARE_COLORS = (
    "navy",
    "darkgreen",
    "maroon",
    "darkviolet",
    "coral",
    "indigo",
    "sienna",
    "crimson",
)
"""Colours no listed method uses (all dark enough to read on white), for the others in the
order a figure meets them."""


def method_color(method: str, index: int) -> str:
    """The colour of ``method``: its own in :data:`METHOD_COLORS`, else the ``index``-th spare
    one (``index``: the method's position in the figure)."""
    return METHOD_COLORS.get(method, _SPARE_COLORS[index % len(_SPARE_COLORS)])


def method_colors(methods: Sequence[str]) -> dict[str, str]:
    """One colour per method of a figure, no two alike.

    A listed method has its own (:data:`METHOD_COLORS`). A variant named after a listed one,
    ``<method>-<suffix>`` (``ddpg-tuned``, ``cadtc-warm``), takes that method's colour when the
    figure draws neither it nor another of its variants, so a reader still finds DDPG in blue;
    every other method takes the next spare colour.

    :param methods: the figure's methods, in its order.
    """
    drawn = set(methods)
    colors: dict[str, str] = {}
    for method in methods:
        if method in METHOD_COLORS:
            colors[method] = METHOD_COLORS[method]
            continue
        bases = [base for base in METHOD_COLORS if method.startswith(f"{base}-")]
        base = max(bases, key=len, default=None)
        if base is not None and base not in drawn and METHOD_COLORS[base] not in colors.values():
            colors[method] = METHOD_COLORS[base]
            continue
        spare = next(
            (color for color in _SPARE_COLORS if color not in colors.values()),
            _SPARE_COLORS[len(colors) % len(_SPARE_COLORS)],
        )
        colors[method] = spare
    return colors


_MARKERS = ("o", "s", "^", "D", "v", "P", "X", "<", ">", "*")


CURVE_METRICS = {
    "mean_aoi": "held-out mean AoI (slots)",
    "mean_energy": "held-out mean energy per UAV-slot (C / C_max)",
}
"""The metrics of Fig. 3 and their axis labels (energy in the unit of Fig. 4 and the tables)."""


def plot_learning_curves(
    curves: Iterable[Row],
    aoi_weight: float = 0.5,
    methods: Sequence[str] = FIG3_METHODS,
    fig: Figure | None = None,
) -> Figure:
    """Fig. 3: held-out mean AoI and mean energy against training episodes and CPU time.

    Four panels: mean AoI (slots) and mean energy per UAV-slot (C / C_max, the unit of
    Fig. 4 and the tables), each against training episodes (top) and against the training
    process's CPU time (bottom). One line per method (:func:`learning_curve`): at each
    evaluation point the mean over the seeds, placed on the CPU-time panels at the seeds'
    mean CPU time up to that point. The band is the 95% Student-t CI over the seeds where
    several seeds reached the point, else the evaluation's own 95% CI over its held-out
    layouts; the title says which. Points without a CPU time (``curves.csv`` written before
    it was recorded: NaN) are left out of the CPU-time panels only. One legend serves the
    whole figure.

    :param curves: the benchmark's ``curves.csv`` rows (``method``, ``aoi_weight``, ``seed``,
        ``episodes``, ``cpu_seconds``, ``mean_aoi``, ``mean_energy`` and their ``_ci95``).
    :param aoi_weight: the lambda drawn (the paper's Fig. 3 uses 0.5).
    :param methods: the learners drawn, where present.
    :param fig: a figure to draw into (default: a new one).
    """
    from matplotlib.artist import Artist
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    rows = [r for r in curves if math.isclose(float(r["aoi_weight"]), aoi_weight, abs_tol=1e-9)]
    fig = fig if fig is not None else Figure(figsize=(11, 8), layout="constrained")
    axes = fig.subplots(2, 2, sharey="col", squeeze=False)
    drawn = [m for m in methods if any(r["method"] == m for r in rows)]
    colors = method_colors(drawn)
    series = {
        (method, metric): learning_curve(rows, method, metric)
        for method in drawn
        for metric in CURVE_METRICS
    }
    timed = [s["cpu_seconds"][np.isfinite(s["cpu_seconds"])] for s in series.values()]
    cpu_max = max((float(t.max()) for t in timed if t.size), default=math.nan)
    scale, unit = _time_unit(cpu_max)
    seeds = {int(n) for s in series.values() for n in s["n_seeds"]}
    over_seeds = "mean over seeds" if max(seeds, default=1) > 1 else "one seed"
    for column, (metric, label) in enumerate(CURVE_METRICS.items()):
        top, bottom = axes[0, column], axes[1, column]
        for method in drawn:
            curve = series[(method, metric)]
            color = colors[method]
            low, high = curve["mean"] - curve["band"], curve["mean"] + curve["band"]
            top.plot(curve["episodes"], curve["mean"], color=color, marker=".")
            top.fill_between(curve["episodes"], low, high, color=color, alpha=0.2, linewidth=0)
            keep = np.isfinite(curve["cpu_seconds"])
            cpu = curve["cpu_seconds"][keep] / scale
            bottom.plot(cpu, curve["mean"][keep], color=color, marker=".")
            bottom.fill_between(cpu, low[keep], high[keep], color=color, alpha=0.2, linewidth=0)
        top.set_xlabel("training episodes")
        bottom.set_xlabel(f"training CPU time ({unit}; {over_seeds})")
        for ax in (top, bottom):
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
        if not drawn:
            top.text(
                0.5, 0.5, "no learning curves at this lambda", ha="center", transform=top.transAxes
            )
        elif math.isnan(cpu_max):
            bottom.text(
                0.5,
                0.5,
                "no CPU times in curves.csv\n(written before they were recorded)",
                ha="center",
                va="center",
                transform=bottom.transAxes,
            )
    fig.suptitle(
        f"Learning curves at λ = {aoi_weight:g} (held-out layouts)\n{_band_text(seeds)}",
        fontsize="medium",
    )
    if drawn:
        handles: list[Artist] = [
            Line2D([], [], color=colors[m], marker=".", label=m) for m in drawn
        ]
        band = "95% CI over the seeds" if min(seeds) > 1 else "95% CI (see the title)"
        handles.append(Patch(color="0.5", alpha=0.3, linewidth=0, label=f"band: {band}"))
        fig.legend(handles=handles, loc="outside lower center", ncol=len(handles))
    return fig


def _time_unit(seconds: float) -> tuple[float, str]:
    """``(seconds per unit, unit)`` for an axis reaching ``seconds``: s, min or h."""
    if not math.isfinite(seconds) or seconds < 120:
        return 1.0, "s"
    if seconds < 2 * 3600:
        return 60.0, "min"
    return 3600.0, "h"


def _band_text(seeds: set[int]) -> str:
    """What Fig. 3's lines and bands are, given the numbers of seeds at its points."""
    if not seeds or max(seeds) == 1:
        return "one seed: line = its evaluation, band = 95% CI over the evaluation's layouts"
    if min(seeds) > 1:
        counts = "-".join(str(n) for n in sorted({min(seeds), max(seeds)}))
        return f"line = mean over {counts} seeds, band = 95% Student-t CI over the seeds"
    return (
        "line = mean over the seeds, band = 95% Student-t CI over the seeds (at points one seed "
        "reached only: 95% CI over its evaluation's layouts)"
    )


def plot_pareto(
    aggregated: Iterable[Row],
    methods: Sequence[str] | None = None,
    fig: Figure | None = None,
) -> Figure:
    """Fig. 4: mean AoI against mean energy over the lambda grid, one series per method.

    Error bars are the 95% CIs over the held-out layouts (``<metric>_ci95`` of
    :func:`aggregate`), and each point is labelled with its lambda. A method's non-dominated
    points are filled and joined by its front; dominated ones (another lambda of the same
    method is no worse in both objectives and better in one) are hollow. The legend, beside
    the axes, names the methods and explains the markers and labels.

    :param aggregated: rows of :func:`aggregate`.
    :param methods: the methods drawn (default: all, in first-seen order).
    :param fig: a figure to draw into (default: a new one).
    """
    from matplotlib.lines import Line2D
    from matplotlib.patheffects import withStroke

    aggregated = list(aggregated)
    methods = method_order(aggregated) if methods is None else list(methods)
    colors = method_colors(methods)
    fig = fig if fig is not None else Figure(figsize=(10.5, 6), layout="constrained")
    ax = fig.subplots()
    handles = []
    # Points closer than 1.5% of the axes' spans share one lambda label (else they overprint).
    drawn = np.array(
        [[r["mean_energy"], r["mean_aoi"]] for r in aggregated if r["method"] in methods]
    )
    spans = np.ptp(drawn, axis=0) if len(drawn) else np.zeros(2)
    close = (0.015 * float(spans[0]), 0.015 * float(spans[1]))
    for index, method in enumerate(methods):
        rows = sorted(
            (r for r in aggregated if r["method"] == method), key=lambda r: r["aoi_weight"]
        )
        if not rows:
            continue
        color = colors[method]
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
        ax.scatter(
            energy[~mask], aoi[~mask], marker=marker, facecolors="none", edgecolors=color, zorder=3
        )
        order = np.argsort(energy[mask])
        ax.plot(energy[mask][order], aoi[mask][order], color=color, marker=marker, zorder=3)
        for text, (x, y) in lambda_labels(rows, close):
            ax.annotate(
                text,
                (x, y),
                xytext=(4, 3),
                textcoords="offset points",
                fontsize=7,
                color=color,
                # A white outline keeps the label readable over error bars and lines.
                path_effects=[withStroke(linewidth=2, foreground="white")],
            )
        label = f"{method} ({int(mask.sum())}/{len(rows)} non-dominated)"
        handles.append(Line2D([], [], color=color, marker=marker, label=label))
    key = "0.3"
    handles += [
        Line2D([], [], color=key, marker="o", label="filled, joined: non-dominated\n(the front)"),
        Line2D(
            [],
            [],
            linestyle="none",
            marker="o",
            markerfacecolor="none",
            markeredgecolor=key,
            label="hollow: dominated by another\nλ of the same method",
        ),
        Line2D(
            [],
            [],
            linestyle="none",
            marker="$0.5$",
            markersize=13,
            color=key,
            label="number beside a point: its λ",
        ),
    ]
    ax.set_xlabel("mean energy per UAV-slot (C / C_max)")
    ax.set_ylabel("mean AoI (slots)")
    ax.set_title("AoI / energy trade-off over λ (held-out layouts, error bars: 95% CI)")
    ax.grid(alpha=0.3)
    fig.legend(handles=handles, loc="outside right upper", fontsize="small")
    return fig


def lambda_labels(
    rows: Sequence[Row], close: tuple[float, float] = (0.0, 0.0)
) -> list[tuple[str, tuple[float, float]]]:
    """Fig. 4's point labels of one method: ``(text, (energy, AoI))`` per group of points.

    Lambdas whose points coincide (a heuristic ignores lambda: one point for the whole grid)
    or lie within ``close`` of the group's first point share one label at that point,
    ``"0, 0.5"``; ``"all λ"`` when the method has one point for more than two lambdas.

    :param rows: one method's rows of :func:`aggregate`, sorted by lambda.
    :param close: the largest (energy, AoI) distances at which two points share a label.
    """
    groups: list[tuple[tuple[float, float], list[float]]] = []
    tolerance = np.asarray(close, dtype=np.float64) + 1e-12
    points = [(float(row["mean_energy"]), float(row["mean_aoi"])) for row in rows]
    for row, point in zip(rows, points, strict=True):
        for where, weights in groups:
            if (np.abs(np.subtract(where, point)) <= tolerance).all():
                weights.append(float(row["aoi_weight"]))
                break
        else:
            groups.append((point, [float(row["aoi_weight"])]))
    identical = len(set(points)) == 1
    labels = []
    for point, weights in groups:
        if len(weights) > 2 and identical:
            text = "all λ"
        else:
            text = ", ".join(f"{w:g}" for w in weights)
        labels.append((text, point))
    return labels


def plot_hypervolume(volumes: Iterable[Row], fig: Figure | None = None) -> Figure:
    """One bar per method: the normalised hypervolume of its seed-averaged front.

    With several seeds each seed's own hypervolume is a dot and the error bar the 95% CI over
    the seeds. The reference point is :func:`hypervolume_reference`.

    :param volumes: rows of :func:`hypervolumes`.
    :param fig: a figure to draw into (default: a new one).
    """
    from matplotlib.patheffects import withStroke

    volumes = list(volumes)
    fig = fig if fig is not None else Figure(figsize=(8, 4.5), layout="constrained")
    ax = fig.subplots()
    x = np.arange(len(volumes))
    heights = [v["hypervolume"] for v in volumes]
    by_method = method_colors([v["method"] for v in volumes])
    colors = [by_method[v["method"]] for v in volumes]
    ax.bar(x, heights, color=colors, alpha=0.8)
    for i, volume in enumerate(volumes):
        seeds = volume["seed_hypervolumes"]
        if len(seeds) > 1:
            ax.scatter(np.full(len(seeds), i), seeds, color="black", s=10, zorder=3)
            ax.errorbar(i, volume["seed_mean"], yerr=volume["seed_ci95"], color="black", capsize=4)
        # Beside the seeds' error bar, not on it.
        ax.annotate(
            f"{volume['hypervolume']:.3f}",
            (i, volume["hypervolume"]),
            xytext=(6, 2),
            textcoords="offset points",
            ha="left",
            va="bottom",
            path_effects=[withStroke(linewidth=2, foreground="white")],
        )
    ax.set_xticks(x, [v["method"] for v in volumes], rotation=30, ha="right")
    ax.set_ylabel("normalised hypervolume (higher is better)")
    several = any(len(v["seed_hypervolumes"]) > 1 for v in volumes)
    ax.set_title(
        "Hypervolume of each method's AoI/energy front (bar: the seed-averaged front)\n"
        f"normalised objectives; reference point {REFERENCE_MARGIN:.0%} beyond the worst corner"
        + ("\ndots: each seed's own front; error bar: 95% CI over the seeds" if several else ""),
        fontsize="medium",
    )
    ax.grid(axis="y", alpha=0.3)
    return fig


def plot_transfer_heatmap(
    rows: Iterable[Row],
    method: str,
    metrics: Sequence[str] = ("mean_aoi", "episode_return"),
    fig: Figure | None = None,
) -> Figure:
    """One method's transfer grid: a heat map per metric against team size N x sensor count K.

    Each cell holds the mean over the held-out layouts and the half-width of its 95% CI; the
    cell of the training scenario (when known) is outlined.

    :param rows: ``transfer.csv`` rows (only those with ``in_grid`` and this method are drawn).
    :param method: the method.
    :param metrics: metric columns, one panel each.
    :param fig: a figure to draw into (default: a new one).
    """
    from matplotlib.patches import Rectangle
    from matplotlib.patheffects import withStroke

    mine = [r for r in rows if r["method"] == method and int(r["in_grid"])]
    if not mine:
        raise ValueError(f"no grid rows of method {method!r}")
    uavs = sorted({int(r["num_uavs"]) for r in mine})
    sensors = sorted({int(r["num_sensors"]) for r in mine})
    cells = {(int(r["num_uavs"]), int(r["num_sensors"])): r for r in mine}
    trained = (mine[0]["trained_num_uavs"], mine[0]["trained_num_sensors"])
    fig = (
        fig if fig is not None else Figure(figsize=(5.2 * len(metrics), 4.5), layout="constrained")
    )
    axes = np.atleast_1d(fig.subplots(1, len(metrics)))
    for ax, metric in zip(axes, metrics, strict=True):
        values = np.full((len(uavs), len(sensors)), np.nan)
        for (n, k), row in cells.items():
            values[uavs.index(n), sensors.index(k)] = float(row[metric])
        # Lower AoI, higher return: the better cells are the light ones in both panels.
        image = ax.imshow(
            values,
            cmap="viridis_r" if metric == "mean_aoi" else "viridis",
            origin="lower",
            aspect="auto",
        )
        fig.colorbar(image, ax=ax, shrink=0.85)
        for (n, k), row in cells.items():
            half = float(row[f"{metric}_ci95"])
            text = f"{float(row[metric]):.3g}" + ("" if math.isnan(half) else f"\n±{half:.2g}")
            ax.text(
                sensors.index(k),
                uavs.index(n),
                text,
                ha="center",
                va="center",
                fontsize="small",
                path_effects=[withStroke(linewidth=2, foreground="white")],
            )
        if trained[0] in uavs and trained[1] in sensors:
            ax.add_patch(
                Rectangle(
                    (sensors.index(trained[1]) - 0.5, uavs.index(trained[0]) - 0.5),
                    1,
                    1,
                    fill=False,
                    edgecolor="red",
                    linewidth=2,
                )
            )
        ax.set_xticks(range(len(sensors)), [str(k) for k in sensors])
        ax.set_yticks(range(len(uavs)), [str(n) for n in uavs])
        ax.set_xlabel("sensors K")
        ax.set_ylabel("UAVs N")
        ax.set_title(METRICS.get(metric, metric))
    kind = " (oracle)" if mine[0]["kind"] == "oracle" else ""
    where = (
        f"trained at N={int(trained[0])}, K={int(trained[1])} (outlined)"
        if not any(isinstance(t, float) and math.isnan(t) for t in trained)
        else "no training scenario"
    )
    fig.suptitle(
        f"{method}{kind}: {where}; mean ± 95% CI over {int(mine[0]['episodes'])} held-out layouts"
    )
    return fig


def plot_transfer_lines(
    rows: Iterable[Row], metric: str = "mean_aoi", fig: Figure | None = None
) -> Figure:
    """``metric`` against team size N along the density line (K / N fixed), one line per
    method, with its 95% CI band over the held-out layouts.

    :param rows: ``transfer.csv`` rows (only those with ``on_density_line`` are drawn).
    :param metric: the metric column.
    :param fig: a figure to draw into (default: a new one).
    """
    line = [r for r in rows if int(r["on_density_line"])]
    if not line:
        raise ValueError("no rows on the density line")
    fig = fig if fig is not None else Figure(figsize=(8, 5), layout="constrained")
    ax = fig.subplots()
    drawn: dict[str, int] = {}
    for i, method in enumerate(method_order(line)):
        mine = sorted((r for r in line if r["method"] == method), key=lambda r: r["num_uavs"])
        first = mine[0]
        color = METHOD_COLORS.get(method, method_color(first["algo"], i))
        # A second method of the same learner (another model of it) gets its own line style.
        style = ("-", "--", ":", "-.")[drawn.get(color, 0) % 4]
        drawn[color] = drawn.get(color, 0) + 1
        n = np.array([float(r["num_uavs"]) for r in mine])
        mean = np.array([float(r[metric]) for r in mine])
        band = np.nan_to_num(np.array([float(r[f"{metric}_ci95"]) for r in mine]))
        label = method + (" (oracle)" if first["kind"] == "oracle" else "")
        if not math.isnan(float(first["trained_num_uavs"])):
            label += f", trained N={int(first['trained_num_uavs'])}"
        ax.plot(n, mean, style, color=color, marker=_MARKERS[i % len(_MARKERS)], label=label)
        ax.fill_between(n, mean - band, mean + band, color=color, alpha=0.2, linewidth=0)
    per_uav = sorted({float(r["num_sensors"]) / float(r["num_uavs"]) for r in line})
    areas = sorted({float(r["area_size_m"]) for r in line})
    area = f"{areas[0]:g} m" if len(areas) == 1 else f"{areas[0]:.0f}-{areas[-1]:.0f} m"
    ax.set_xlabel("UAVs N")
    ax.set_xticks(sorted({int(r["num_uavs"]) for r in line}))
    ax.set_ylabel(METRICS.get(metric, metric))
    ax.set_title(
        f"{METRICS.get(metric, metric)} against team size at fixed SNs per UAV "
        f"(K/N ~ {np.mean(per_uav):.3g}), area side {area}\n"
        f"band: 95% CI over {int(line[0]['episodes'])} held-out layouts",
        fontsize="medium",
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    return fig
