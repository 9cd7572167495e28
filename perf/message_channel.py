"""Lost, stale and noisy messages: mean AoI and return against the message channel.

Every model and heuristic is evaluated on the same held-out episodes (``--episodes``,
``--seed``) through a :class:`~sb3_uav.envs.uav_aoi.message_channel.MessageChannel` swept one
parameter at a time: the loss p (``--losses``), the delay in slots (``--delays``) and the
noise std (``--noises``), the others at 0. The channel's drops and noise are drawn from the
evaluation seed, so every method meets the same ones. Methods that read the joint view
(CADTC, CADTC-noSC, ``auction-joint``) exchange messages; the others (DDPG, ``auction``,
which pools the whole team's local observations as a central auctioneer would) have none and
are evaluated once, their values repeated along each sweep as flat references.

Writes ``OUT/message_channel.csv`` (one row per method and channel: means and 95% CI
half-widths over the episodes, and the paired change against the perfect channel on the same
episodes, ``*_change`` with its CI) and the figure ``--figure``.

Run: ``python perf/message_channel.py`` (the models of docs/benchmark-data/models/ at
lambda 0.5 and the two CADTC-noSC ones, which are not tracked: ``sb3-uav benchmark --preset
docs/benchmark-data/nosc/preset.yaml --out nosc`` retrains them into ``nosc/runs/models/``;
100 episodes, seed 0, about 5 CPU-minutes) or, e.g., ``python perf/message_channel.py
--models m1.zip m2.zip --heuristics auction --losses 0 0.5 --delays --noises --episodes 10``.
"""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path
from typing import Any

from sb3_uav.envs.uav_aoi.message_channel import MessageChannel

from sb3_uav.analysis.methods import Method, resolve_heuristic, resolve_model
from sb3_uav.cli_args import add_trust_model_argument
from sb3_uav.evaluation import EvaluationResult, confidence_half_width, evaluate_on_heldout

MODELS = Path("docs/benchmark-data/models")
NOSC_MODELS = Path("nosc/runs/models")  # not tracked: retrained by the nosc preset (above)
DEFAULT_MODELS = [
    *(MODELS / f"cadtc_lam0.5_seed{seed}.zip" for seed in (0, 1, 2)),
    *(NOSC_MODELS / f"cadtc-nosc_lam0.5_seed{seed}.zip" for seed in (0, 1)),
    MODELS / "ddpg_lam0.5_seed0.zip",
]
SWEEPS = {"loss": "loss", "delay": "delay_slots", "noise": "noise_std"}
"""Sweep name -> the MessageChannel field it varies."""
COLUMNS = [
    "method",
    "algo",
    "sweep",
    "loss",
    "delay_slots",
    "noise_std",
    "messages",
    "n_episodes",
    "seed",
    *(
        f"{metric}{suffix}"
        for metric in ("mean_aoi", "episode_return")  # METRIC_COLUMNS
        for suffix in ("", "_ci95", "_change", "_change_ci95")
    ),
    "seconds",
]
METRIC_COLUMNS = ("mean_aoi", "episode_return")


def channels(args: argparse.Namespace) -> list[tuple[str, MessageChannel]]:
    """``(sweep, channel)`` for every value of every sweep, the other parameters at 0."""
    values = {"loss": args.losses, "delay": args.delays, "noise": args.noises}
    return [
        (sweep, MessageChannel(**{SWEEPS[sweep]: value}))
        for sweep, sweep_values in values.items()
        for value in sweep_values
    ]


def methods(args: argparse.Namespace, config: Any) -> list[Method]:
    """Every model (named by its file stem) and heuristic (built for ``config``)."""
    models = [resolve_model(path, trust_model=args.trust_model) for path in args.models]
    heuristics = [resolve_heuristic(name, config, seed=args.seed) for name in args.heuristics]
    return models + heuristics


def measure(args: argparse.Namespace) -> list[dict[str, Any]]:
    """One CSV row per method and channel, with the paired change against every message
    arriving (the same episodes: the layouts do not depend on the channel)."""
    from sb3_uav.envs import UAVAoIConfig

    rows = []
    for method in methods(args, UAVAoIConfig()):
        rows.extend(measure_method(args, method))
    return rows


def measure_method(args: argparse.Namespace, method: Method) -> list[dict[str, Any]]:
    """The rows of one method; it is checked once and evaluated once per distinct channel it
    meets (once in all without messages)."""
    from sb3_uav.envs import UAVAoIConfig

    name, algo = method.label, method.algo if method.is_model else "heuristic"
    config = method.scenario or UAVAoIConfig()
    check = method.check(config)
    messages = check.view == "joint"
    results: dict[MessageChannel, tuple[EvaluationResult, float]] = {}
    rows = []
    for sweep, channel in [("perfect", MessageChannel()), *channels(args)]:
        key = channel if messages else MessageChannel()
        if key not in results:
            start = time.process_time()
            result = evaluate_on_heldout(
                method.policy,
                config,
                n_episodes=args.episodes,
                seed=args.seed,
                trained_config=method.trained_config,
                message_channel=key,
                model_check=check,
            )
            results[key] = result, round(time.process_time() - start, 2)
        if sweep == "perfect":
            continue
        (result, seconds), (perfect, _) = results[key], results[MessageChannel()]
        row = {
            "method": name,
            "algo": algo,
            "sweep": sweep,
            **channel.to_dict(),
            "messages": messages,
            "n_episodes": args.episodes,
            "seed": args.seed,
            "seconds": seconds,
        }
        for metric in METRIC_COLUMNS:
            values, base = getattr(result, metric), getattr(perfect, metric)
            row[metric] = float(values.mean())
            row[f"{metric}_ci95"] = confidence_half_width(values)
            row[f"{metric}_change"] = float((values - base).mean())
            row[f"{metric}_change_ci95"] = confidence_half_width(values - base)
        rows.append(row)
        print(
            f"{name:28s} {sweep:5s} {channel.describe():48s} "
            f"AoI {row['mean_aoi']:.3f} ± {row['mean_aoi_ci95']:.3f}  "
            f"return {row['episode_return']:.1f} ± {row['episode_return_ci95']:.1f} "
            f"(change {row['episode_return_change']:+.2f} ± "
            f"{row['episode_return_change_ci95']:.2f})",
            flush=True,
        )
    return rows


def write_csv(rows: list[dict[str, Any]], path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)


def read_csv(path: Path) -> list[dict[str, Any]]:
    with path.open(newline="") as file:
        rows = list(csv.DictReader(file))
    for row in rows:
        for key in ["loss", "delay_slots", "noise_std", *COLUMNS[9:-1]]:
            row[key] = float(row[key])
        row["messages"] = row["messages"] == "True"
    return rows


def plot(rows: list[dict[str, Any]], path: Path) -> None:
    """Mean AoI, return and the paired return change against each swept parameter, one line
    per method with its 95% CI as error bars; methods without messages dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sweeps = [sweep for sweep in SWEEPS if any(row["sweep"] == sweep for row in rows)]
    names = list(dict.fromkeys(row["method"] for row in rows))
    labels = {"loss": "message loss p", "delay": "delay (slots)", "noise": "noise std"}
    metrics = ("mean_aoi", "episode_return", "episode_return_change")
    fig, axes = plt.subplots(
        len(metrics), len(sweeps), figsize=(4.6 * len(sweeps), 10), squeeze=False, sharey="row"
    )
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for column, sweep in enumerate(sweeps):
        for index, name in enumerate(names):
            points = [row for row in rows if row["sweep"] == sweep and row["method"] == name]
            x = [row[SWEEPS[sweep]] for row in points]
            style = "-" if points[0]["messages"] else "--"
            for line, metric in enumerate(metrics):
                axes[line, column].errorbar(
                    x,
                    [row[metric] for row in points],
                    yerr=[row[f"{metric}_ci95"] for row in points],
                    linestyle=style,
                    marker="o",
                    markersize=3,
                    capsize=2,
                    color=colours[index % len(colours)],
                    label=name + ("" if points[0]["messages"] else " (no messages)"),
                )
            for axis in axes[:, column]:
                axis.set_xticks(sorted(set(x)))
        axes[-1, column].set_xlabel(labels[sweep])
    axes[0, 0].set_ylabel("mean AoI (slots, lower is better)")
    axes[1, 0].set_ylabel("return (higher is better)")
    axes[2, 0].set_ylabel("return change vs every message\n(paired, same episodes)")
    for axis in axes.ravel():
        axis.grid(alpha=0.3)
    first = rows[0]
    fig.suptitle(
        f"Lost, stale and noisy messages: {int(first['n_episodes'])} held-out episodes, "
        f"seed {first['seed']}\nerror bars: 95% CI over the episodes (in the bottom row, "
        "of the paired differences)",
        fontsize=10,
    )
    handles, legend_labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, legend_labels, loc="lower center", ncol=4, fontsize=8)
    fig.tight_layout(rect=(0, 0.07, 1, 0.97))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", type=Path, nargs="*", default=DEFAULT_MODELS)
    add_trust_model_argument(parser, "the --models files")
    parser.add_argument("--heuristics", nargs="*", default=["auction", "auction-joint"])
    parser.add_argument("--losses", type=float, nargs="*", default=[0.0, 0.1, 0.3, 0.5, 0.8, 1.0])
    parser.add_argument("--delays", type=int, nargs="*", default=[0, 1, 2])
    parser.add_argument("--noises", type=float, nargs="*", default=[0.0, 0.05, 0.1, 0.2])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("docs/benchmark-data/messages"))
    parser.add_argument("--figure", type=Path, default=Path("docs/images/message_channel.png"))
    parser.add_argument(
        "--replot", action="store_true", help="only redraw the figure from OUT's CSV"
    )
    args = parser.parse_args()
    table = args.out / "message_channel.csv"
    missing = [str(path) for path in args.models if not Path(path).exists()]
    if missing and not args.replot:
        parser.error(f"no model {', '.join(missing)} (this script's docstring says how to retrain)")
    if not args.replot:
        write_csv(measure(args), table)
    plot(read_csv(table), args.figure)
    print(f"wrote {table} and {args.figure}")


if __name__ == "__main__":
    main()
