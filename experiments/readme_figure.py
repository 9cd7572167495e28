"""The README's and docs/results.md's overview figure: the return of the main methods on the
paper setting at lambda = 0.5, with their 95% CIs, from docs/benchmark-data/overview.csv (its
comment header says where each number of docs/results.md it copies comes from).

Horizontal bars sorted by return, best first: the planner (an oracle), the learners and the
heuristics in three colours, the lower bound of any policy as a dashed line. From the
repository root:

    python experiments/readme_figure.py          # writes docs/images/overview.png
"""

from __future__ import annotations

import argparse
import csv
from collections.abc import Sequence
from pathlib import Path

DATA = Path("docs/benchmark-data/overview.csv")
OUT = Path("docs/images/overview.png")
COLOURS = {"oracle": "#7f7f7f", "learner": "#1f77b4", "heuristic": "#ff7f0e"}
LABELS = {
    "oracle": "oracle (sees the whole state)",
    "learner": "learner (3 seeds)",
    "heuristic": "heuristic",
}


def read_rows(path: Path) -> list[dict[str, str]]:
    """The CSV's rows, its ``#`` comment lines skipped."""
    with path.open(encoding="utf-8", newline="") as handle:
        lines = [line for line in handle if not line.startswith("#")]
    return list(csv.DictReader(lines))


def draw(rows: list[dict[str, str]], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    bounds = [row for row in rows if row["kind"] == "bound"]
    methods = sorted(
        (row for row in rows if row["kind"] != "bound"),
        key=lambda row: float(row["return"]),
        reverse=True,
    )
    returns = [float(row["return"]) for row in methods]
    left = 10 * (min(returns) // 10) - 10  # the bars start at the axis, a round return
    positions = list(range(len(methods)))[::-1]  # best at the top
    figure, axes = plt.subplots(figsize=(8, 0.42 * len(methods) + 1.6), dpi=120)
    axes.barh(
        positions,
        [value - left for value in returns],
        left=left,
        xerr=[float(row["return_ci95"]) for row in methods],
        color=[COLOURS[row["kind"]] for row in methods],
        error_kw={"capsize": 3, "elinewidth": 1, "ecolor": "black"},
        height=0.7,
    )
    for position, row in zip(positions, methods, strict=True):
        value, half_width = float(row["return"]), float(row["return_ci95"])
        text = f"{value:.1f} ± {half_width:.1f}"
        if value - left >= 30:  # inside a long bar, at its start
            axes.text(left + 1, position, text, va="center", color="white", fontsize=8)
        else:  # right of a short bar's whisker
            axes.text(value + half_width + 1, position, text, va="center", fontsize=8)
    right = max(returns)
    for bound in bounds:
        value = float(bound["return"])
        right = max(right, value)
        axes.axvline(value, color="black", linestyle="--", linewidth=1)
        axes.text(
            value - 0.8, positions[1], f"lower bound\n(any policy)\n{value:.1f}", ha="right",
            va="center", fontsize=8,
        )  # fmt: skip
    axes.set_yticks(positions, [row["method"] for row in methods], fontsize=9)
    axes.set_xlim(left, right + 4)
    axes.set_ylim(positions[-1] - 0.9, positions[0] + 0.6)
    axes.set_xlabel("episode return (team reward; higher is better), mean ± 95% CI")
    axes.set_title("Paper setting, lambda = 0.5, the same 100 held-out test layouts", fontsize=10)
    kinds = [kind for kind in COLOURS if any(row["kind"] == kind for row in methods)]
    axes.legend(
        handles=[Patch(color=COLOURS[kind], label=LABELS[kind]) for kind in kinds],
        loc="lower right",
        fontsize=8,
        framealpha=0.9,
    )
    axes.grid(axis="x", alpha=0.3)
    axes.set_axisbelow(True)
    figure.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(out)
    plt.close(figure)


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    parser.add_argument(
        "--data", type=Path, default=DATA, help=f"the numbers to draw (default {DATA})"
    )
    parser.add_argument("--out", type=Path, default=OUT, help=f"the PNG to write (default {OUT})")
    arguments = parser.parse_args(argv)
    draw(read_rows(arguments.data), arguments.out)
    print(f"wrote {arguments.out}")


if __name__ == "__main__":
    main()
