"""The Pareto study's points in Fig. 4 (docs/results.md, "The Pareto study's points").

Every complete trial of the Pareto study (the ``sb3-uav tune --objective pareto`` commands of
that section; one model each: the tuned DDPG's recipe at 2,000 episodes, training seed 0, at
the lambda the study chose) is evaluated on the 100 test layouts of Fig. 4 (evaluation seed 0;
the study ranked them on validation layouts, seed 1). Writes ``episodes.csv`` in ``--data``
(default docs/benchmark-data/fig4/pareto; the benchmark's per-layout columns, method
``ddpg-pareto-2k``, one lambda per trial), then draws them beside Fig. 4's planner and tuned
DDPG (``--fig4``, default docs/benchmark-data/fig4): ``fig4_with_study.png``,
``hypervolume.png`` and ``table.md`` in ``--data``. From the repository root:

    python experiments/pareto_points.py --study runs/pareto/ddpg-pareto
    python experiments/pareto_points.py --replot     # from the CSVs only
"""

from __future__ import annotations

import argparse
import functools
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from sb3_uav import evaluate_on_heldout
from sb3_uav.analysis import plot_data, plots
from sb3_uav.analysis.methods import resolve_model
from sb3_uav.benchmark import EPISODE_COLUMNS, load_results, read_csv
from sb3_uav.evaluation import METRICS
from sb3_uav.files import write_csv, write_text_atomic, write_with

DATA = Path("docs/benchmark-data/fig4/pareto")
FIG4 = Path("docs/benchmark-data/fig4")
METHOD = "ddpg-pareto-2k"
SHOWN = ("planner", "ddpg-tuned", METHOD)
"""Fig. 4's methods drawn beside the study's points: the learners' corner only, so its 17
points spread out (the heuristics, at energy 0.96-1.0, are in Fig. 4 itself)."""


def evaluate_trials(study: Path, episodes: int, seed: int) -> list[dict[str, Any]]:
    """Per-layout rows of every complete trial's model on evaluation seed ``seed``."""
    trials = [row for row in read_csv(study / "trials.csv") if row["state"] == "COMPLETE"]
    if not trials:
        raise SystemExit(f"{study}/trials.csv has no complete trial")
    rows = []
    for trial in trials:
        path = study / f"trial_{trial['trial']:04d}" / "seed_0.zip"
        method = resolve_model(path)
        config = method.trained_config
        if config is None:
            raise SystemExit(f"{path}: no run configuration beside it")
        result = evaluate_on_heldout(method.policy, config, n_episodes=episodes, seed=seed)
        print(f"trial {trial['trial']}: lambda {config.aoi_weight:.3f}, {result.summary()}")
        for episode in range(result.n_episodes):
            row: dict[str, Any] = {
                "method": METHOD,
                "aoi_weight": round(config.aoi_weight, 4),
                "seed": 0,
                "episode": episode,
            }
            row.update({metric: float(getattr(result, metric)[episode]) for metric in METRICS})
            rows.append(row)
    return rows


def draw(data: Path = DATA, fig4: Path = FIG4) -> str:
    """Fig. 4 (``fig4``) with the study's points (``data``/episodes.csv), the hypervolumes and
    their table, written into ``data``; returns the table."""
    benchmark = load_results(fig4)
    study_rows = read_csv(data / "episodes.csv", EPISODE_COLUMNS)
    aggregated = plot_data.aggregate([*benchmark.episodes, *study_rows])
    shown = [row for row in aggregated if row["method"] in SHOWN]
    volumes = sorted(
        plot_data.hypervolumes(shown, benchmark.config), key=lambda v: SHOWN.index(v["method"])
    )
    write_with(
        data / "fig4_with_study.png",
        functools.partial(plots.plot_pareto(shown, methods=SHOWN).savefig, dpi=120),
    )
    write_with(
        data / "hypervolume.png",
        functools.partial(plots.plot_hypervolume(volumes).savefig, dpi=120),
    )
    points = sorted(
        (row for row in aggregated if row["method"] == METHOD), key=lambda r: r["aoi_weight"]
    )
    lines = [
        f"| {METHOD} lambda | mean AoI | mean energy | return | collisions |",
        "|---|---|---|---|---|",
    ]
    for row in points:
        lines.append(
            f"| {row['aoi_weight']:.3f} | {row['mean_aoi']:.3f} ± {row['mean_aoi_ci95']:.3f} "
            f"| {row['mean_energy']:.4f} | {row['episode_return']:.1f} "
            f"± {row['episode_return_ci95']:.1f} | {row['collisions']:.2f} |"
        )
    lines += ["", "| method | hypervolume | non-dominated lambdas |", "|---|---|---|"]
    for volume in volumes:
        front = ", ".join(f"{weight:g}" for weight in volume["front_aoi_weights"])
        lines.append(f"| {volume['method']} | {volume['hypervolume']:.4f} | {front} |")
    table = "\n".join(lines) + "\n"
    write_text_atomic(data / "table.md", table)
    return table


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    parser.add_argument("--study", type=Path, help="the study's folder (trials.csv, trial_N/)")
    parser.add_argument("--episodes", type=int, default=100, help="test layouts (default 100)")
    parser.add_argument("--seed", type=int, default=0, help="evaluation seed (default 0)")
    parser.add_argument("--replot", action="store_true", help="only redraw from the CSVs")
    parser.add_argument(
        "--data", type=Path, default=DATA, help=f"the study's data folder (default {DATA})"
    )
    parser.add_argument(
        "--fig4", type=Path, default=FIG4, help=f"Fig. 4's benchmark tables (default {FIG4})"
    )
    args = parser.parse_args(argv)
    if not args.replot:
        if args.study is None:
            parser.error("--study is required unless --replot")
        rows = evaluate_trials(args.study, args.episodes, args.seed)
        write_csv(args.data / "episodes.csv", rows)
    print(draw(args.data, args.fig4))


if __name__ == "__main__":
    main()
