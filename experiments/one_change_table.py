"""The learners' one-change-at-a-time table of docs/results.md ("One change at a time, for the
learners") from one_change_learners.csv and the heuristics' one_change.csv.

Per change and learner: the mean over the training seeds of the mean AoI and the return on the
100 test layouts, and the learner's return minus auction's in the same scenario, with the
half-width of the 95% Student-t CI over the seeds (auction is deterministic: one value per
scenario). Prints a Markdown table; from the repository root:

    python experiments/one_change_table.py
"""

from __future__ import annotations

import argparse
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sb3_uav.benchmark import read_csv
from sb3_uav.evaluation import confidence_half_width

DATA = Path("docs/benchmark-data/scenarios")
LEARNERS = ("ddpg-tuned-2k", "cadtc-tuned-2k")


def with_ci(values: np.ndarray) -> str:
    half_width = confidence_half_width(values)
    mean = f"{values.mean():+.1f}" if values.mean() > 0 else f"{values.mean():.1f}"
    return mean if np.isnan(half_width) else f"{mean} ± {half_width:.1f}"


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    parser.add_argument(
        "--data",
        type=Path,
        default=DATA,
        help=f"the folder of one_change.csv and one_change_learners.csv (default {DATA})",
    )
    data = parser.parse_args(argv).data
    # one_change.csv's rows give the changes in one_change.sh's order; a change no learner ran
    # (the authors' whole scenario, say) is left out of the table.
    auction = {
        row["change"]: float(row["episode_return"])
        for row in read_csv(data / "one_change.csv")
        if row["policy"] == "auction"
    }
    runs: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for row in read_csv(data / "one_change_learners.csv"):
        runs[row["change"], row["policy"]].append(row)
    header = ["scenario", "auction: return"]
    for learner in LEARNERS:
        header += [f"{learner}: seeds, AoI / return", f"{learner} - auction"]
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for change in auction:
        if not any((change, learner) in runs for learner in LEARNERS):
            continue
        cells = [change, f"{auction[change]:.1f}"]
        for learner in LEARNERS:
            rows = runs.get((change, learner), [])
            if not rows:
                cells += ["(not run)", ""]
                continue
            aoi = np.array([float(row["mean_aoi"]) for row in rows])
            returns = np.array([float(row["episode_return"]) for row in rows])
            cells += [
                f"{len(rows)}, {aoi.mean():.2f} / {with_ci(returns)}",
                with_ci(returns - auction[change]),
            ]
        print("| " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
