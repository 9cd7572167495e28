"""Throughput of the SB3 VecEnvs: the native UAVVecEnv against the SuperSuit path and the core.

One *agent-step* is one UAV stepped by one slot, its next observation included. On the
default scenario (N = 5 UAVs, K = 10 sensors, wind on) and for n_envs = 1, 8, 64 env copies
this times, side by side in one run:

- ``core``: ``sb3_uav.envs.UAVAoIBatch(config, n_envs)`` stepped with random actions, reset every
  ``episode_length`` steps (the floor: no VecEnv at all);
- ``native local`` / ``native joint`` / ``native centralized``: ``sb3_uav.vec_env.UAVVecEnv``
  as ``make_uav_vec_env`` / ``make_cadtc_vec_env`` / ``make_centralized_vec_env`` build it
  (infos, episode statistics and auto-reset included);
- ``supersuit local`` / ``supersuit joint``: the old training path, the PettingZoo env (with
  ``JointObservationWrapper`` for joint) through ``sb3_uav.pettingzoo_vec_env`` (SuperSuit,
  the AgentSlotVecEnv fixes and SB3's VecMonitor).

The timing is ``perf/env_throughput.py``'s (best of ``--repeats`` runs of at least
``--min-time`` s after a warm-up, resets amortised inside the timed loop, actions drawn before
timing), except that the rows take turns: run r of every row comes before run r + 1 of any,
so a change of background load hits all rows alike. Targets: at n_envs >= 8 the native
VecEnv gives >= 20x the agent-steps/s of the SuperSuit path and is within 3x of the bare core.

Usage::

    python perf/vec_env_throughput.py            # full run (~1-2 min on 2 cores)
    python perf/vec_env_throughput.py --quick    # smoke test (a few s)
    python perf/vec_env_throughput.py --json out.json
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

# Run as a script from anywhere: the repository root holds `sb3_uav` and `perf`.
REPO_ROOT = Path(__file__).resolve().parents[1]
if str(REPO_ROOT) not in sys.path:
    sys.path.insert(0, str(REPO_ROOT))

from sb3_uav.envs import UAVAoIConfig, uav_aoi_v0  # noqa: E402
from sb3_uav.envs.uav_aoi.joint_observation import JointObservationWrapper  # noqa: E402

from perf.env_throughput import (  # noqa: E402
    SEED,
    Case,
    Result,
    _run,
    core_case,
    machine_info,
    summarise,
    timing,
    write_report,
)
from sb3_uav.vec_env import (  # noqa: E402
    make_cadtc_vec_env,
    make_centralized_vec_env,
    make_uav_vec_env,
)
from sb3_uav.vec_env.pettingzoo_bridge import pettingzoo_vec_env  # noqa: E402

N_ENVS = (1, 8, 64)
TARGET_VS_SUPERSUIT = 20.0
TARGET_CORE_SLOWDOWN = 3.0
TARGET_MIN_N_ENVS = 8
CEILING = "core / supersuit local"

NATIVE: dict[str, Callable[..., Any]] = {
    "native local": make_uav_vec_env,
    "native joint": make_cadtc_vec_env,
    "native centralized": make_centralized_vec_env,
}


def _supersuit(config: UAVAoIConfig, n_envs: int, joint: bool) -> Any:
    parallel_env = uav_aoi_v0.parallel_env(config)
    if joint:
        parallel_env = JointObservationWrapper(parallel_env)
    return pettingzoo_vec_env(parallel_env, n_envs=n_envs, seed=SEED)


def vec_env_case(impl: str, config: UAVAoIConfig, n_envs: int) -> Case:
    """A VecEnv row: ``impl`` is a key of NATIVE or ``supersuit local``/``supersuit joint``."""
    if impl in NATIVE:
        venv = NATIVE[impl](config, n_envs=n_envs, seed=SEED)
    else:
        venv = _supersuit(config, n_envs, joint=impl == "supersuit joint")
    venv.reset()
    rng = np.random.default_rng(SEED)
    shape = (config.episode_length, venv.num_envs, *venv.action_space.shape)
    actions = rng.uniform(-1.0, 1.0, shape).astype(np.float32)
    return Case(
        impl=impl,
        config=config,
        num_envs=n_envs,
        agents_per_call=n_envs * config.num_uavs,
        reset=lambda: None,
        step=lambda t: venv.step(actions[t]),
        resets_itself=True,
        close=venv.close,
    )


def measure_round_robin(
    cases: list[Case], min_time_s: float, repeats: int, warmup_s: float
) -> list[Result]:
    """``env_throughput.measure`` for all cases at once, taking turns: repeat r of every row
    runs before repeat r + 1 of any, so a change of background load hits every row alike and
    the ratios stay fair. Each row keeps its best run."""
    for case in cases:
        _run(case, warmup_s, min_calls=2)
    runs: list[list[tuple[int, float]]] = [[] for _ in cases]
    for _ in range(repeats):
        for case, case_runs in zip(cases, runs, strict=True):
            case_runs.append(_run(case, min_time_s, min_calls=3))
    for case in cases:
        if case.close is not None:
            case.close()
    return [summarise(case, case_runs) for case, case_runs in zip(cases, runs, strict=True)]


def ratios(results: list[Result]) -> dict[str, dict[str, float]]:
    """Per n_envs: native / supersuit (same view) and core / native, agent-steps/s."""
    rate = {(r.impl, r.num_envs): r.agent_steps_per_s for r in results}
    out: dict[str, dict[str, float]] = {}
    for n_envs in sorted({r.num_envs for r in results}):
        row: dict[str, float] = {}
        for view in ("local", "joint"):
            native, supersuit = (
                rate.get((f"native {view}", n_envs)),
                rate.get((f"supersuit {view}", n_envs)),
            )
            if native and supersuit:
                row[f"native {view} / supersuit {view}"] = native / supersuit
        core = rate.get(("core", n_envs))
        if core and rate.get(("supersuit local", n_envs)):
            # No VecEnv over the core can beat the core: the ceiling of native / supersuit.
            row[CEILING] = core / rate[("supersuit local", n_envs)]
        for impl in NATIVE:
            if core and rate.get((impl, n_envs)):
                row[f"core / {impl}"] = core / rate[(impl, n_envs)]
        out[f"n_envs={n_envs}"] = row
    return out


def print_table(results: list[Result], n_envs_values: tuple[int, ...]) -> None:
    impls = list(dict.fromkeys(r.impl for r in results))
    rate = {(r.impl, r.num_envs): r for r in results}
    header = f"{'agent-steps/s':<22}" + "".join(f"{f'n_envs={n}':>16}" for n in n_envs_values)
    print(header)
    print("-" * len(header))
    for impl in impls:
        cells = "".join(
            f"{rate[(impl, n)].agent_steps_per_s:>16,.0f}" if (impl, n) in rate else f"{'-':>16}"
            for n in n_envs_values
        )
        print(f"{impl:<22}{cells}")
    print(f"\n{'us per step call':<22}" + "".join(f"{f'n_envs={n}':>16}" for n in n_envs_values))
    for impl in impls:
        cells = "".join(
            f"{rate[(impl, n)].us_per_call:>16,.1f}" if (impl, n) in rate else f"{'-':>16}"
            for n in n_envs_values
        )
        print(f"{impl:<22}{cells}")


def print_ratios(summary: dict[str, dict[str, float]]) -> None:
    print("\nRatios (agent-steps/s):")
    for n_envs, row in summary.items():
        for key, value in row.items():
            print(f"  {n_envs:<11}{key:<40}{value:>8.2f}x")
    print(
        f"\nTargets at n_envs >= {TARGET_MIN_N_ENVS}: native >= {TARGET_VS_SUPERSUIT:.0f}x the "
        f"SuperSuit path, core / native <= {TARGET_CORE_SLOWDOWN:.0f}x"
    )
    for n_envs, row in summary.items():
        if int(n_envs.split("=")[1]) < TARGET_MIN_N_ENVS:
            continue
        for key, value in row.items():
            if key == CEILING:
                print(f"  {n_envs:<11}{key:<40}{value:>8.2f}x  (the ceiling of native / supersuit)")
                continue
            if "supersuit" in key:
                met = value >= TARGET_VS_SUPERSUIT
            else:
                met = value <= TARGET_CORE_SLOWDOWN
            print(f"  {n_envs:<11}{key:<40}{value:>8.2f}x  {'met' if met else 'MISSED'}")


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="short runs (smoke test)")
    parser.add_argument("--n-envs", type=int, nargs="+", default=list(N_ENVS))
    parser.add_argument("--min-time", type=float, default=None, help="seconds per measurement")
    parser.add_argument("--repeats", type=int, default=None, help="measurements per row")
    parser.add_argument("--json", type=Path, default=None, help="also write the results here")
    args = parser.parse_args(argv)
    min_time_s, repeats, warmup_s = timing(args)
    n_envs_values = tuple(args.n_envs)

    info = machine_info()
    print(
        f"SB3 VecEnv throughput, {info['date']}; numpy {info['numpy']}, python "
        f"{info['python']}, {info['cpu_count']} CPUs; default scenario (N=5, K=10); best of "
        f"{repeats} x >= {min_time_s:g} s per row, resets amortised\n"
    )
    config = UAVAoIConfig()
    wall_start = time.perf_counter()
    cases = []
    for n_envs in n_envs_values:
        for impl in ("core", *NATIVE, "supersuit local", "supersuit joint"):
            if impl == "core":
                case = core_case(config, n_envs)
                case.impl = "core"
            else:
                case = vec_env_case(impl, config, n_envs)
            cases.append(case)
    results = measure_round_robin(cases, min_time_s, repeats, warmup_s)
    print_table(results, n_envs_values)
    summary = ratios(results)
    print_ratios(summary)
    wall_s = time.perf_counter() - wall_start
    print(f"\ntotal wall time {wall_s:.0f} s")
    settings = {"min_time_s": min_time_s, "repeats": repeats, "n_envs": n_envs_values}
    return write_report(info, settings, results, summary, args.json)


if __name__ == "__main__":
    main()
