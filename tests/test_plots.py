"""The benchmark's figures drawn from hand-made rows: Fig. 3 (learning curves against episodes
and CPU time, mean and 95% CI over seeds, energy in C / C_max, one legend) and Fig. 4
(points labelled with their lambda, dominated points hollow and explained in the legend)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from matplotlib.collections import PathCollection

from sb3_uav.analysis import plot_data, plots

T_975_1 = 12.7062  # Student-t quantile 0.975 with 1 degree of freedom


def curve_row(seed: int, episodes: float, aoi: float, cpu: float, **extra) -> dict:
    return {
        "method": "ddpg",
        "aoi_weight": 0.5,
        "seed": seed,
        "episodes": episodes,
        "cpu_seconds": cpu,
        "mean_aoi": aoi,
        "mean_aoi_ci95": 0.5,
        "mean_energy": 0.9 + 0.01 * seed,
        "mean_energy_ci95": 0.002,
        **extra,
    }


def test_learning_curve_mean_and_ci_over_seeds():
    rows = [
        curve_row(0, 10.0, 4.0, 10.0),
        curve_row(1, 10.0, 6.0, 20.0),
        curve_row(0, 20.0, 3.0, math.nan),  # one seed only, no CPU time recorded
        curve_row(0, 10.0, 9.0, 1.0, method="cadtc"),  # another method: not in ddpg's curve
    ]
    curve = plot_data.learning_curve(rows, "ddpg", "mean_aoi")
    assert curve["episodes"].tolist() == [10.0, 20.0]
    assert curve["mean"].tolist() == [5.0, 3.0]
    # Two seeds: s = sqrt(2), half-width t * s / sqrt(2) = t; one seed: its own CI over layouts.
    assert curve["band"] == pytest.approx([T_975_1, 0.5], rel=1e-4)
    assert curve["cpu_seconds"][0] == 15.0 and math.isnan(curve["cpu_seconds"][1])
    assert curve["n_seeds"].tolist() == [2, 1]
    energy = plot_data.learning_curve(rows, "ddpg", "mean_energy")
    assert energy["mean"] == pytest.approx([0.905, 0.9])


def test_a_resumed_seeds_points_a_vector_step_off_the_grid_join_the_others():
    # A resumed run evaluates 1.3 episodes (one vector step of 32 copies) after the grid.
    rows = [curve_row(0, 5000.0, 4.0, 1.0), curve_row(1, 4998.72, 6.0, 1.0)]
    rows.append(curve_row(0, 6000.0, 3.0, 2.0))
    curve = plot_data.learning_curve(rows, "ddpg", "mean_aoi")
    assert curve["episodes"] == pytest.approx([4999.36, 6000.0])
    assert curve["n_seeds"].tolist() == [2, 1] and curve["mean"].tolist() == [5.0, 3.0]


def test_a_seed_resumed_between_evaluations_joins_the_others_at_each_point():
    # Resumed from a checkpoint between two evaluations, a seed evaluates 77 episodes before
    # the grid of the others (every 2,000); one point per grid point, never two of one seed.
    rows = [curve_row(0, 2000.0 * k - 77.0, 4.0, 10.0 * k) for k in (1, 2, 3)]
    rows += [curve_row(seed, 2000.0 * k, 6.0, 5.0 * k) for seed in (1, 2) for k in (1, 2, 3)]
    curve = plot_data.learning_curve(rows, "ddpg", "mean_aoi")
    assert curve["n_seeds"].tolist() == [3, 3, 3]
    assert curve["mean"] == pytest.approx([16 / 3] * 3)
    assert curve["cpu_seconds"] == pytest.approx([20 / 3, 40 / 3, 20.0])
    # Two points of one seed closer than the tolerance stay two points.
    close = [curve_row(0, 2000.0, 4.0, 1.0), curve_row(0, 2100.0, 5.0, 2.0)]
    close += [curve_row(0, 4000.0, 4.0, 3.0), curve_row(0, 6000.0, 4.0, 4.0)]
    assert plot_data.learning_curve(close, "ddpg", "mean_aoi")["n_seeds"].tolist() == [1, 1, 1, 1]


def lines_of(ax) -> list[tuple[list[float], list[float]]]:
    return [(list(line.get_xdata()), list(line.get_ydata())) for line in ax.get_lines()]


def test_fig3_panels_units_bands_and_one_legend():
    rows = [curve_row(seed, e, 10.0 - e / 10 + seed, 60.0 * e) for seed in (0, 1) for e in (10, 20)]
    fig = plots.plot_learning_curves(rows, aoi_weight=0.5)
    assert len(fig.axes) == 4
    (aoi_episodes, energy_episodes), (aoi_cpu, energy_cpu) = np.reshape(fig.axes, (2, 2))
    # Top: against episodes; bottom: against the seeds' mean CPU time, here in minutes
    # (600 and 1200 s: seeds 0 and 1 spent the same).
    assert lines_of(aoi_episodes) == [([10.0, 20.0], [9.5, 8.5])]
    assert lines_of(aoi_cpu) == [([10.0, 20.0], [9.5, 8.5])]
    assert aoi_episodes.get_xlabel() == "training episodes"
    assert aoi_cpu.get_xlabel() == "training CPU time (min; mean over seeds)"
    # Energy in the unit of Fig. 4 and the tables, not watts.
    for ax in (energy_episodes, energy_cpu):
        assert "C / C_max" in ax.get_ylabel()
        assert lines_of(ax)[0][1] == pytest.approx([0.905, 0.905])
    assert not any("W)" in ax.get_ylabel() or "power" in ax.get_ylabel() for ax in fig.axes)
    # The band: the CI over the two seeds, whose AoI differ by 1: t * (1 / sqrt(2)) / sqrt(2).
    (band,) = aoi_episodes.collections
    low, high = band.get_paths()[0].vertices[:, 1].min(), band.get_paths()[0].vertices[:, 1].max()
    assert high - 9.5 == pytest.approx(T_975_1 / 2, rel=1e-4)
    assert 8.5 - low == pytest.approx(T_975_1 / 2, rel=1e-4)
    title = fig.get_suptitle()
    assert "λ = 0.5" in title and "mean over 2 seeds" in title and "CI over the seeds" in title
    # One legend for the whole figure: the method and what the band is.
    assert [ax.get_legend() for ax in fig.axes] == [None] * 4
    (legend,) = fig.legends
    assert [t.get_text() for t in legend.get_texts()] == ["ddpg", "band: 95% CI over the seeds"]


def test_fig3_with_one_seed_and_without_cpu_times():
    rows = [curve_row(0, e, 5.0, math.nan) for e in (10, 20)]
    fig = plots.plot_learning_curves(rows, aoi_weight=0.5)
    top, _, bottom, _ = fig.axes
    assert "one seed" in fig.get_suptitle() and "layouts" in fig.get_suptitle()
    assert lines_of(top) == [([10.0, 20.0], [5.0, 5.0])]
    assert lines_of(bottom) == [([], [])]
    assert any("no CPU times" in text.get_text() for text in bottom.texts)
    assert bottom.get_xlabel() == "training CPU time (s; one seed)"
    # CPU times in hours beyond two hours.
    rows = [curve_row(0, e, 5.0, 3600.0 * e / 4) for e in (10, 20)]
    _, _, bottom, _ = plots.plot_learning_curves(rows, aoi_weight=0.5).axes
    assert lines_of(bottom)[0][0] == [2.5, 5.0]
    assert bottom.get_xlabel().startswith("training CPU time (h;")


def test_fig3_without_curves_at_the_lambda():
    fig = plots.plot_learning_curves([curve_row(0, 10, 5.0, 1.0)], aoi_weight=1.0)
    assert fig.legends == []
    assert any("no learning curves" in t.get_text() for t in fig.axes[0].texts)


def test_fig4_lambda_labels_and_hollow_dominated_points():
    aggregated = [
        {"method": "a", "aoi_weight": w, "mean_aoi": aoi, "mean_energy": energy}
        for w, aoi, energy in ((0.0, 2.0, 0.9), (0.5, 3.0, 0.95), (1.0, 1.0, 1.0))
    ]
    for row in aggregated:
        row.update(mean_aoi_ci95=0.1, mean_energy_ci95=0.01)
    fig = plots.plot_pareto(aggregated)
    (ax,) = fig.axes
    # Every point labelled with its lambda, beside it.
    labels = {text.get_text(): text.xy for text in ax.texts}
    assert labels == {"0": (0.9, 2.0), "0.5": (0.95, 3.0), "1": (1.0, 1.0)}
    # lambda 0.5 is dominated by lambda 0 (less energy and less AoI): hollow; the front joins
    # lambda 0 and 1.
    (hollow,) = [c for c in ax.collections if isinstance(c, PathCollection)]
    assert hollow.get_offsets().tolist() == [[0.95, 3.0]]
    assert hollow.get_facecolors().size == 0 or (hollow.get_facecolors()[:, 3] == 0).all()
    assert ([0.9, 1.0], [2.0, 1.0]) in lines_of(ax)
    assert ax.get_legend() is None
    (legend,) = fig.legends
    texts = [t.get_text() for t in legend.get_texts()]
    assert texts[0] == "a (2/3 non-dominated)"
    assert any(t.startswith("hollow: dominated") for t in texts)
    assert any(t.startswith("filled, joined: non-dominated") for t in texts)
    assert "number beside a point: its λ" in texts
    assert "C / C_max" in ax.get_xlabel()


def test_fig4_points_that_coincide_share_one_label():
    def rows(*points):
        return [
            {"aoi_weight": w, "mean_energy": energy, "mean_aoi": aoi}
            for w, (energy, aoi) in zip((0.0, 0.5, 1.0), points, strict=True)
        ]

    # A heuristic ignores lambda: one point, one label for the whole grid.
    assert plots.lambda_labels(rows((1.0, 4.0), (1.0, 4.0), (1.0, 4.0))) == [("all λ", (1.0, 4.0))]
    two_at_one = rows((0.9, 5.0), (0.9, 5.0), (0.95, 4.0))
    assert plots.lambda_labels(two_at_one) == [("0, 0.5", (0.9, 5.0)), ("1", (0.95, 4.0))]
    # Within ``close`` of a group's first point: the same label; beyond it: its own.
    near = rows((0.9, 5.0), (0.901, 5.05), (0.95, 4.0))
    assert [text for text, _ in plots.lambda_labels(near)] == ["0", "0.5", "1"]
    assert [text for text, _ in plots.lambda_labels(near, (0.002, 0.1))] == ["0, 0.5", "1"]
    # Three lambdas merged by ``close`` but not identical are listed, not "all λ".
    assert plots.lambda_labels(rows((0.9, 5.0), (0.9, 5.01), (0.9, 5.02)), (0.0, 0.1)) == [
        ("0, 0.5, 1", (0.9, 5.0))
    ]


def test_hypervolume_bars_and_labels():
    volumes = [
        {
            "method": "a",
            "hypervolume": 0.5,
            "seed_hypervolumes": [0.4, 0.6],
            "seed_mean": 0.5,
            "seed_ci95": 0.1,
        },
        {
            "method": "b",
            "hypervolume": 0.25,
            "seed_hypervolumes": [0.25],
            "seed_mean": 0.25,
            "seed_ci95": math.nan,
        },
    ]
    fig = plots.plot_hypervolume(volumes)
    (ax,) = fig.axes
    assert [patch.get_height() for patch in ax.patches] == [0.5, 0.25]
    assert [(t.get_text(), t.xy) for t in ax.texts] == [("0.500", (0, 0.5)), ("0.250", (1, 0.25))]
    assert "95% CI over the seeds" in ax.get_title()


def test_every_method_has_a_colour_of_its_own():
    from sb3_uav.analysis.plots import METHOD_COLORS, method_color
    from sb3_uav.baselines.heuristics import HEURISTICS
    from sb3_uav.learners.registry import LEARNERS

    methods = list(dict.fromkeys([*LEARNERS, *HEURISTICS, "planner", "a-method-of-a-user"]))
    colors = [method_color(method, index) for index, method in enumerate(methods)]
    assert len(set(colors)) == len(colors)
    assert len(set(METHOD_COLORS.values())) == len(METHOD_COLORS)


def test_a_variant_takes_its_learners_colour_unless_that_is_drawn():
    from sb3_uav.analysis.plots import METHOD_COLORS, method_colors

    colors = method_colors(["ddpg-tuned", "cadtc-warm", "auction", "ddpg-pareto", "cadtc-nosc"])
    assert colors["ddpg-tuned"] == METHOD_COLORS["ddpg"]
    assert colors["cadtc-warm"] == METHOD_COLORS["cadtc"]
    # cadtc-nosc is a method of its own, not a variant of cadtc; a second ddpg variant gets
    # a spare colour rather than DDPG's again.
    assert colors["cadtc-nosc"] == METHOD_COLORS["cadtc-nosc"]
    assert colors["ddpg-pareto"] not in METHOD_COLORS.values()
    assert len(set(colors.values())) == len(colors)
    # With DDPG itself in the figure its variant keeps off DDPG's blue.
    both = method_colors(["ddpg", "ddpg-tuned"])
    assert both["ddpg"] == METHOD_COLORS["ddpg"] != both["ddpg-tuned"]
