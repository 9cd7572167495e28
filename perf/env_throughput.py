"""Throughput of the UAV AoI environment: batched core, PettingZoo and SB3 views, naive loop.

One *agent-step* is one UAV stepped by one slot, its next observation included. For each
N in (5, 20, 50) UAVs with K = 2N sensors this times:

- ``core B=b``: ``sb3_uav.envs.UAVAoIBatch`` stepping b = 1, 64, 1024 envs per call;
- ``pettingzoo``: the ParallelEnv view (B = 1), dict actions in, dicts out;
- ``sb3 vecenv``: ``sb3_uav.vec_env.make_uav_vec_env`` (one slot per UAV, parameter sharing;
  skipped with a note when that module is not importable);
- ``naive loop``: ``perf/naive_env.py``, the same step and observations written with
  per-UAV, per-sensor Python loops (the denominator of the speed-ups).

Resets are amortised as in training: every implementation is reset each ``episode_length``
steps inside the timed region (the SB3 VecEnv resets itself). Actions are drawn before
timing, uniform in [-1, 1]^2, in the form each implementation takes (arrays, dicts of
arrays, plain lists for the naive loop). Each figure is the best of ``--repeats``
measurements of at least ``--min-time`` seconds after a warm-up: background load only ever
slows a run down, so the best run is the least disturbed one.

Usage::

    python perf/env_throughput.py               # full run (~1 min on 2 cores)
    python perf/env_throughput.py --quick       # smoke test (~5 s)
    python perf/env_throughput.py --json out.json
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

# Run as a script from anywhere: the repository root holds `perf` (`naive_env`).
REPO_ROOT = Path(__file__).resolve().parents[1]
if str(REPO_ROOT) not in sys.path:
    sys.path.insert(0, str(REPO_ROOT))

from sb3_uav.envs import UAVAoIBatch, UAVAoIConfig, uav_aoi_v0  # noqa: E402

from perf.naive_env import NaiveUAVAoIEnv  # noqa: E402

FULL_UAVS = (5, 20, 50)
QUICK_UAVS = (5, 20)
FULL_BATCHES = (1, 64, 1024)
QUICK_BATCHES = (1, 64, 1024)
SEED = 0

TARGET_CORE_SPEEDUP = 50.0
TARGET_PETTINGZOO_SPEEDUP = 1.0
# Headline rows of the ratios (the targets are stated for these).
CORE_HEADLINE_BATCH = 1024
HEADLINE_UAVS = 5


@dataclass
class Result:
    """One measured row of the table."""

    impl: str
    num_uavs: int
    num_sensors: int
    num_envs: int
    agent_steps_per_s: float
    median_agent_steps_per_s: float
    us_per_call: float
    ns_per_agent_step_sensor: float
    calls: int


@dataclass
class Case:
    """A thing to time: ``step(t)`` performs call ``t`` of an episode, ``reset()`` starts one.

    :param agents_per_call: agent-steps done by one ``step`` call (B x N).
    :param resets_itself: the implementation resets at the time limit on its own (SB3).
    """

    impl: str
    config: UAVAoIConfig
    num_envs: int
    agents_per_call: int
    reset: Callable[[], Any]
    step: Callable[[int], Any]
    resets_itself: bool = False
    close: Callable[[], Any] | None = None


def _actions(config: UAVAoIConfig, num_envs: int) -> np.ndarray:
    """One episode of actions ``(T, num_envs, N, 2)``, the same draw for every implementation."""
    rng = np.random.default_rng(SEED)
    return rng.uniform(-1.0, 1.0, (config.episode_length, num_envs, config.num_uavs, 2))


def core_case(config: UAVAoIConfig, num_envs: int) -> Case:
    core = UAVAoIBatch(config, num_envs=num_envs)
    core.reset(seed=SEED)
    actions = _actions(config, num_envs)
    return Case(
        impl=f"core B={num_envs}",
        config=config,
        num_envs=num_envs,
        agents_per_call=num_envs * config.num_uavs,
        reset=core.reset,
        step=lambda t: core.step(actions[t]),
    )


def pettingzoo_case(config: UAVAoIConfig) -> Case:
    env = uav_aoi_v0.parallel_env(config)
    env.reset(seed=SEED)
    joint = _actions(config, 1)[:, 0].astype(np.float32)
    actions = [
        {agent: joint[t, n] for n, agent in enumerate(env.possible_agents)}
        for t in range(config.episode_length)
    ]
    return Case(
        impl="pettingzoo",
        config=config,
        num_envs=1,
        agents_per_call=config.num_uavs,
        reset=env.reset,
        step=lambda t: env.step(actions[t]),
        close=env.close,
    )


def sb3_case(config: UAVAoIConfig, num_envs: int) -> Case | None:
    """The SB3 parameter-sharing VecEnv, or ``None`` when ``sb3_uav.vec_env`` is missing."""
    try:
        from sb3_uav.vec_env import make_uav_vec_env
    except ImportError as error:
        print(f"note: skipping the SB3 VecEnv rows (sb3_uav.vec_env not importable: {error})")
        return None
    venv = make_uav_vec_env(config=config, n_envs=num_envs, seed=SEED)
    venv.reset()
    slots = num_envs * config.num_uavs
    actions = _actions(config, num_envs).astype(np.float32).reshape(-1, slots, 2)
    return Case(
        impl=f"sb3 vecenv n_envs={num_envs}",
        config=config,
        num_envs=num_envs,
        agents_per_call=slots,
        reset=lambda: None,
        step=lambda t: venv.step(actions[t]),
        resets_itself=True,
        close=venv.close,
    )


def naive_case(config: UAVAoIConfig) -> Case:
    env = NaiveUAVAoIEnv(config)
    env.reset(seed=SEED)
    actions = _actions(config, 1)[:, 0].tolist()
    return Case(
        impl="naive loop",
        config=config,
        num_envs=1,
        agents_per_call=config.num_uavs,
        reset=env.reset,
        step=lambda t: env.step(actions[t]),
    )


def _run(case: Case, min_time_s: float, min_calls: int) -> tuple[int, float]:
    """Step (resetting every episode_length calls) for at least min_time_s and min_calls."""
    episode_length = case.config.episode_length
    case.reset()
    calls = 0
    t = 0
    start = time.perf_counter()
    while True:
        case.step(t)
        calls += 1
        t += 1
        if t == episode_length:
            t = 0
            if not case.resets_itself:
                case.reset()
        elapsed = time.perf_counter() - start
        if elapsed >= min_time_s and calls >= min_calls:
            return calls, elapsed


def measure(case: Case, min_time_s: float, repeats: int, warmup_s: float) -> Result:
    _run(case, warmup_s, min_calls=2)
    runs = [_run(case, min_time_s, min_calls=3) for _ in range(repeats)]
    if case.close is not None:
        case.close()
    return summarise(case, runs)


def summarise(case: Case, runs: list[tuple[int, float]]) -> Result:
    """The row of ``case`` from its timed runs ``(calls, elapsed seconds)``: the best run's
    rate (and the median), the fastest call.

    :param case: what was timed.
    :param runs: what :func:`_run` returned for each repeat.
    """
    rates = [calls * case.agents_per_call / elapsed for calls, elapsed in runs]
    best = max(rates)
    num_sensors = case.config.num_sensors
    return Result(
        impl=case.impl,
        num_uavs=case.config.num_uavs,
        num_sensors=num_sensors,
        num_envs=case.num_envs,
        agent_steps_per_s=best,
        median_agent_steps_per_s=float(np.median(rates)),
        us_per_call=min(elapsed / calls for calls, elapsed in runs) * 1e6,
        ns_per_agent_step_sensor=1e9 / (best * num_sensors),
        calls=sum(calls for calls, _ in runs),
    )


def timing(args: argparse.Namespace) -> tuple[float, int, float]:
    """``(min_time_s, repeats, warmup_s)``: ``--min-time`` and ``--repeats``, by default
    0.1 s and 1 with ``--quick``, else 1 s and 3, and a warm-up of at most 0.25 s.

    :param args: parsed arguments with ``quick``, ``min_time`` and ``repeats``.
    """
    min_time_s = args.min_time if args.min_time is not None else (0.1 if args.quick else 1.0)
    repeats = args.repeats if args.repeats is not None else (1 if args.quick else 3)
    return min_time_s, repeats, min(0.25, min_time_s)


def write_report(
    info: dict[str, Any],
    settings: dict[str, Any],
    results: list[Result],
    summary: dict[str, Any],
    path: Path | None,
) -> dict[str, Any]:
    """The JSON report of a run (machine, settings, rows, summary), written to ``path``.

    :param info: :func:`machine_info`.
    :param settings: how the run was timed.
    :param results: the measured rows.
    :param summary: the ratios.
    :param path: the ``--json`` file; None writes nothing.
    """
    report = {
        "machine": info,
        "settings": settings,
        "results": [asdict(result) for result in results],
        "summary": summary,
    }
    if path is not None:
        path.write_text(json.dumps(report, indent=2) + "\n")
        print(f"wrote {path}")
    return report


def machine_info() -> dict[str, Any]:
    return {
        "date": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpu_count": os.cpu_count(),
        "OPENBLAS_CORETYPE": os.environ.get("OPENBLAS_CORETYPE"),
    }


def _find(results: list[Result], impl: str, num_uavs: int) -> Result | None:
    for result in results:
        if result.impl == impl and result.num_uavs == num_uavs:
            return result
    return None


def ratios(results: list[Result], uav_counts: tuple[int, ...]) -> dict[str, Any]:
    """Speed-ups over the naive loop and the cost growth with N against N x K."""
    out: dict[str, Any] = {"speedup_vs_naive": {}, "scaling": {}}
    for num_uavs in uav_counts:
        naive = _find(results, "naive loop", num_uavs)
        if naive is None:
            continue
        for result in results:
            if result.num_uavs == num_uavs and result.impl != "naive loop":
                key = f"{result.impl} / naive, N={num_uavs}"
                out["speedup_vs_naive"][key] = result.agent_steps_per_s / naive.agent_steps_per_s
    core = _find(results, f"core B={CORE_HEADLINE_BATCH}", HEADLINE_UAVS)
    pettingzoo = _find(results, "pettingzoo", HEADLINE_UAVS)
    naive = _find(results, "naive loop", HEADLINE_UAVS)
    if core and naive:
        out["core_B1024_N5_vs_naive"] = core.agent_steps_per_s / naive.agent_steps_per_s
    if pettingzoo and naive:
        out["pettingzoo_N5_vs_naive"] = pettingzoo.agent_steps_per_s / naive.agent_steps_per_s
    # Cost per joint step grows no faster than N x K  <=>  the cost per (agent-step x K)
    # does not grow: its ratio to the smallest N is <= 1.
    smallest = min(uav_counts)
    for impl in dict.fromkeys(result.impl for result in results):
        base = _find(results, impl, smallest)
        if base is None:
            continue
        growth = {}
        for num_uavs in uav_counts:
            row = _find(results, impl, num_uavs)
            if row is not None and num_uavs != smallest:
                growth[f"N={num_uavs}"] = {
                    "joint_step_cost_growth": (row.us_per_call / row.num_envs)
                    / (base.us_per_call / base.num_envs),
                    "nk_growth": (row.num_uavs * row.num_sensors)
                    / (base.num_uavs * base.num_sensors),
                    "cost_per_agent_step_sensor_ratio": row.ns_per_agent_step_sensor
                    / base.ns_per_agent_step_sensor,
                }
        out["scaling"][impl] = growth
    return out


def print_table(results: list[Result]) -> None:
    header = (
        f"{'implementation':<24}{'N':>4}{'K':>5}{'B':>6}{'agent-steps/s':>15}"
        f"{'(median)':>13}{'us/call':>12}{'ns/(agent-step*K)':>19}"
    )
    print(header)
    print("-" * len(header))
    for r in results:
        print(
            f"{r.impl:<24}{r.num_uavs:>4}{r.num_sensors:>5}{r.num_envs:>6}"
            f"{r.agent_steps_per_s:>15,.0f}{r.median_agent_steps_per_s:>13,.0f}"
            f"{r.us_per_call:>12,.1f}{r.ns_per_agent_step_sensor:>19,.1f}"
        )


def _verdict(value: float, target: float) -> str:
    return "met" if value >= target else "MISSED"


def print_ratios(summary: dict[str, Any]) -> None:
    print("\nSpeed-up over the naive loop (agent-steps/s ratio):")
    for key, value in summary["speedup_vs_naive"].items():
        print(f"  {key:<40}{value:>9.2f}x")
    print("\nTargets:")
    if "core_B1024_N5_vs_naive" in summary:
        value = summary["core_B1024_N5_vs_naive"]
        print(
            f"  core(B=1024, N=5) / naive(N=5) = {value:.1f}x "
            f"(target >= {TARGET_CORE_SPEEDUP:.0f}x: {_verdict(value, TARGET_CORE_SPEEDUP)})"
        )
    if "pettingzoo_N5_vs_naive" in summary:
        value = summary["pettingzoo_N5_vs_naive"]
        print(
            f"  pettingzoo(B=1, N=5) / naive(N=5) = {value:.2f}x "
            f"(target >= {TARGET_PETTINGZOO_SPEEDUP:.0f}x: "
            f"{_verdict(value, TARGET_PETTINGZOO_SPEEDUP)})"
        )
    print(
        "\nScaling against N=5 (target: cost per joint step grows no faster than N x K, "
        "i.e. cost per (agent-step x K) ratio <= 1):"
    )
    for impl, growth in summary["scaling"].items():
        for key, g in growth.items():
            ok = "met" if g["cost_per_agent_step_sensor_ratio"] <= 1.0 else "MISSED"
            print(
                f"  {impl:<24}{key:<6} joint-step cost x{g['joint_step_cost_growth']:<8.1f}"
                f"N*K x{g['nk_growth']:<6.0f} per (agent-step*K) "
                f"x{g['cost_per_agent_step_sensor_ratio']:.2f} ({ok})"
            )


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer configs, short runs")
    parser.add_argument("--json", type=Path, default=None, help="also write the results here")
    parser.add_argument("--min-time", type=float, default=None, help="seconds per measurement")
    parser.add_argument("--repeats", type=int, default=None, help="measurements per row")
    parser.add_argument("--sb3-n-envs", type=int, default=1, help="env copies of the SB3 row")
    args = parser.parse_args(argv)

    uav_counts = QUICK_UAVS if args.quick else FULL_UAVS
    batches = QUICK_BATCHES if args.quick else FULL_BATCHES
    min_time_s, repeats, warmup_s = timing(args)

    info = machine_info()
    print(
        f"UAV AoI env throughput, {info['date']}; numpy {info['numpy']}, "
        f"python {info['python']}, {info['cpu_count']} CPUs, "
        f"OPENBLAS_CORETYPE={info['OPENBLAS_CORETYPE']}"
    )
    print(
        f"best of {repeats} x >= {min_time_s:g} s per row; resets amortised (every "
        "episode_length steps, inside the timing)\n"
    )
    wall_start = time.perf_counter()
    results: list[Result] = []
    sb3_available = True
    for num_uavs in uav_counts:
        config = UAVAoIConfig(num_uavs=num_uavs, num_sensors=2 * num_uavs)
        cases = [naive_case(config), pettingzoo_case(config)]
        if sb3_available:
            case = sb3_case(config, args.sb3_n_envs)
            sb3_available = case is not None
            if case is not None:
                cases.append(case)
        cases.extend(core_case(config, num_envs) for num_envs in batches)
        for case in cases:
            results.append(measure(case, min_time_s, repeats, warmup_s))
            print(f"  measured {case.impl:<24} N={num_uavs}", file=sys.stderr, flush=True)
    print()
    print_table(results)
    summary = ratios(results, uav_counts)
    print_ratios(summary)
    wall_s = time.perf_counter() - wall_start
    print(f"\ntotal wall time {wall_s:.0f} s")
    settings = {
        "quick": args.quick,
        "min_time_s": min_time_s,
        "repeats": repeats,
        "warmup_s": warmup_s,
        "resets": "amortised: every episode_length steps, inside the timed region",
        "sb3_n_envs": args.sb3_n_envs,
        "wall_s": wall_s,
    }
    return write_report(info, settings, results, summary, args.json)


if __name__ == "__main__":
    main()
