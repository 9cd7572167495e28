"""Planner and bound cost: CPU seconds of ``PlannerPolicy`` per evaluated episode as a
function of the episode length T, the team size N and the sensor count K, and of
``aoi_lower_bound`` as a function of T.

Each planner point evaluates ``--episodes`` held-out episodes in one batch
(``evaluate_on_heldout``, seed 0) and divides the process CPU time by them. Two fits follow:

- the power law ``seconds per episode = c T^a N^b K^g`` (least squares on the logarithms), for
  the exponents; at these sizes NumPy's per-call overhead dominates, so it does not
  extrapolate to large K;
- the cost model that ``sb3-uav evaluate --policy planner`` uses for its estimate
  (``sb3_uav.baselines.planner.PLANNER_COST``): a batch of B episodes costs
  ``T^2 N (p + q m) + B T^2 N^2 K (K + 1) (r + s m)`` seconds with ``m = min(N, K)``, the
  rounds of the rollouts' auction: NumPy's per-call overhead (shared by the batch) plus the
  arithmetic over the K + 1 candidates of every rollout (non-negative least squares on the
  batch times, relative errors). Each of the T slots rolls out the rest of the episode once
  per UAV, hence the ``T^2 N``.

Run on one core (``OMP_NUM_THREADS=1``)::

    OMP_NUM_THREADS=1 python perf/planner_cost.py --episodes 2

``--points`` measures only some of the points, ``--known`` adds points measured before to the
fits (a measurement split over two runs on a busy machine).

The results and the fits are in docs/performance.md ("Planner and bound cost").
"""

from __future__ import annotations

import argparse
import itertools
import time

import numpy as np
from sb3_uav.envs.config import UAVAoIConfig

from sb3_uav.baselines.planner import PlannerPolicy, aoi_lower_bound
from sb3_uav.evaluation import evaluate_on_heldout

POINTS = (
    *itertools.product((25,), (3, 5), (10, 20)),
    (50, 3, 10),
    (25, 10, 10),
    (25, 5, 40),
)
"""(T, N, K) measured: a small grid, a longer episode, a larger team and more sensors."""
BOUND_LENGTHS = (25, 50, 100, 200)


def planner_seconds(length: int, team: int, sensors: int, episodes: int) -> float:
    """CPU seconds per episode of the planner on ``episodes`` held-out layouts in one batch.

    :param length: T, slots per episode.
    :param team: N, UAVs.
    :param sensors: K, SNs.
    :param episodes: episodes evaluated together.
    """
    config = UAVAoIConfig(num_uavs=team, num_sensors=sensors, episode_length=length)
    policy = PlannerPolicy(config)
    started = time.process_time()
    evaluate_on_heldout(policy, config, n_episodes=episodes, seed=0)
    return (time.process_time() - started) / episodes


def bound_seconds(length: int) -> float:
    """CPU seconds of one ``aoi_lower_bound`` at episode length ``length`` (other fields at
    their defaults).

    :param length: T, slots per episode.
    """
    started = time.process_time()
    aoi_lower_bound(UAVAoIConfig(episode_length=length))
    return time.process_time() - started


def fit(points: list[tuple[int, int, int, float]]) -> tuple[float, float, float, float]:
    """``(c, a, b, g)`` of ``seconds = c T^a N^b K^g``, least squares on the logarithms.

    :param points: ``(T, N, K, seconds)`` rows.
    """
    rows = np.array([(1.0, np.log(t), np.log(n), np.log(k)) for t, n, k, _ in points])
    target = np.log([seconds for *_, seconds in points])
    (log_c, a, b, g), *_ = np.linalg.lstsq(rows, target, rcond=None)
    return float(np.exp(log_c)), float(a), float(b), float(g)


def cost_features(length: int, team: int, sensors: int, batch: int) -> np.ndarray:
    """The terms of the cost model (see the module docstring) for a batch of ``batch``
    episodes: overhead per rollout step and per auction round, arithmetic per rollout step and
    per auction round.

    :param length: T.
    :param team: N.
    :param sensors: K.
    :param batch: B, episodes stepped together.
    """
    steps = length**2 * team
    rounds = min(team, sensors)
    work = batch * steps * team * sensors * (sensors + 1)
    return np.array([steps, steps * rounds, work, work * rounds], dtype=float)


def fit_cost(points: list[tuple[int, int, int, float]], batch: int) -> tuple[float, ...]:
    """``(p, q, r, s)`` of the cost model, non-negative least squares on the batch times,
    weighted by ``1 / time`` (relative errors).

    :param points: ``(T, N, K, seconds per episode)`` rows, measured on batches of ``batch``.
    :param batch: the episodes of each measured batch.
    """
    from scipy.optimize import nnls

    rows = np.array([cost_features(t, n, k, batch) / (s * batch) for t, n, k, s in points])
    coefficients, _ = nnls(rows, np.ones(len(points)))
    return tuple(float(value) for value in coefficients)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=2, help="episodes per planner point")
    parser.add_argument(
        "--points", nargs="+", metavar="T,N,K", help="measure these points (default: POINTS)"
    )
    parser.add_argument(
        "--known",
        nargs="+",
        default=[],
        metavar="T,N,K,SECONDS",
        help="points measured before (CPU s per episode), added to the fits",
    )
    args = parser.parse_args()
    measured = [tuple(int(v) for v in p.split(",")) for p in args.points] if args.points else POINTS
    points = []
    for text in args.known:
        length, team, sensors, seconds = text.split(",")
        points.append((int(length), int(team), int(sensors), float(seconds)))
    print("| T | N | K | planner CPU s / episode |\n|---|---|---|---|")
    for length, team, sensors, seconds in points:
        print(f"| {length} | {team} | {sensors} | {seconds:.3f} | (known)")
    for length, team, sensors in measured:
        seconds = planner_seconds(length, team, sensors, args.episodes)
        points.append((length, team, sensors, seconds))
        print(f"| {length} | {team} | {sensors} | {seconds:.3f} |", flush=True)
    c, a, b, g = fit(points)
    print(f"\nfit: seconds per episode = {c:.3g} T^{a:.2f} N^{b:.2f} K^{g:.2f}")
    for length, team, sensors, seconds in points:
        model = c * length**a * team**b * sensors**g
        print(f"  T={length} N={team} K={sensors}: measured {seconds:.3f}, fit {model:.3f}")
    coefficients = fit_cost(points, args.episodes)
    print(f"\ncost model (p, q, r, s) = ({', '.join(f'{v:.4g}' for v in coefficients)})")
    for length, team, sensors, seconds in points:
        features = cost_features(length, team, sensors, args.episodes)
        model = features @ np.array(coefficients) / args.episodes
        print(f"  T={length} N={team} K={sensors}: measured {seconds:.3f}, model {model:.3f}")
    print("\n| T | bound CPU s |\n|---|---|")
    for length in BOUND_LENGTHS:
        print(f"| {length} | {bound_seconds(length):.3f} |", flush=True)


if __name__ == "__main__":
    main()
