"""The ``sb3-uav`` console entry point.

Subcommands live in a registry (``SUBCOMMANDS``): each is a ``Subcommand`` with a function
adding its arguments and a function running it, registered with ``register_subcommand``.
Arguments that build the scenario (``--config``, ``--set``, ``--aoi-weight``) come from
``add_config_arguments`` / ``config_from_args`` so every subcommand reads configs the same
way. This module delivers ``evaluate``, ``train`` and ``benchmark`` and registers ``tune``
(``sb3_uav.tuning.cli``)::

    sb3-uav evaluate --policy greedy --episodes 100 --seed 0 [--json] [--config file.yaml]
                     [--set num_uavs=3 ...] [--aoi-weight 0.5] [--no-progress]

Building the parser imports only light modules (``sb3_uav.cli_args``, ``sb3_uav.envs``, the numpy
heuristics), so ``sb3-uav --help`` and ``sb3-uav COMMAND --help`` need neither torch,
Stable-Baselines3, matplotlib nor Optuna: each subcommand's run function imports what it
needs.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

from sb3_uav import __version__
from sb3_uav.baselines.heuristics import HEURISTICS
from sb3_uav.cli.compare import COMPARE
from sb3_uav.cli.train import TRAIN
from sb3_uav.cli_args import (
    SCENARIO_NAMES,
    Subcommand,
    UsageParser,
    add_config_arguments,
    add_message_channel_arguments,
    add_torch_threads_argument,
    add_trust_model_argument,
    config_from_args,
    learner_names,
    message_channel_from_args,
    model_file_problem,
    non_empty_text,
    non_negative_int,
    positive_float,
    positive_int,
    set_torch_threads,
    unrecognized_message,
)
from sb3_uav.envs.config import ScenarioTooLarge
from sb3_uav.tuning.cli import TUNE, add_heartbeat_arguments

if TYPE_CHECKING:
    from sb3_uav.envs.config import UAVAoIConfig
    from sb3_uav.evaluation import EvaluationResult, SeesState

__all__ = [
    "SUBCOMMANDS",
    "Subcommand",
    "add_config_arguments",
    "build_parser",
    "config_from_args",
    "main",
    "register_subcommand",
    "unrecognized_message",
]

SUBCOMMANDS: dict[str, Subcommand] = {}


def register_subcommand(subcommand: Subcommand) -> Subcommand:
    """Add ``subcommand`` to the CLI (a name can be registered once).

    :param subcommand: the subcommand to add.
    """
    if subcommand.name in SUBCOMMANDS:
        raise ValueError(f"sb3-uav subcommand {subcommand.name!r} is already registered")
    SUBCOMMANDS[subcommand.name] = subcommand
    return subcommand


def _add_evaluate_arguments(parser: argparse.ArgumentParser) -> None:
    # What is evaluated: one of a group, so a trained model (--model) can join it later.
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument(
        "--policy",
        choices=sorted(HEURISTICS),
        help="a baseline that needs no learning (planner: an oracle that sees the whole state; "
        "planner-local: each UAV plans on its own joint observation)",
    )
    source.add_argument(
        "--model",
        type=Path,
        metavar="NAME.zip",
        help="a saved SB3 model: trained by `sb3-uav train` (learner and scenario from NAME.yaml "
        "beside it, changed by --config/--set) or saved from Python (learner read from the zip, "
        "scenario from the defaults or --config/--set)",
    )
    add_trust_model_argument(parser, "--model")
    parser.add_argument(
        "--episodes", type=positive_int, default=100, help="held-out episodes (default 100)"
    )
    parser.add_argument(
        "--seed",
        type=non_negative_int,
        default=0,
        help="evaluation seed (layouts from EVAL_SEED_OFFSET + seed; default 0)",
    )
    add_torch_threads_argument(parser, "the evaluation")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")
    parser.add_argument(
        "--per-episode",
        action="store_true",
        help="with --json, also each metric's per-episode values (default: the summary only)",
    )
    parser.add_argument(
        "--no-bound",
        action="store_true",
        help="skip the AoI lower bound (a MILP; skipped anyway beyond 200-slot episodes)",
    )
    parser.add_argument(
        "--allow-long",
        action="store_true",
        help="run the planner even when its estimated time is over 10 minutes (refused "
        "without this flag; the estimate is printed before it starts)",
    )
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    add_config_arguments(parser)
    add_message_channel_arguments(
        parser,
        "Here the evaluation's channel, drawn from the evaluation seed; a model without "
        "messages is evaluated as it is, with a 'no messages' note.",
    )


def _run_evaluate(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    if args.per_episode and not args.json:
        parser.error("--per-episode goes with --json (the table shows the summary only)")
    if args.trust_model and args.model is None:
        parser.error("--trust-model goes with --model (a --policy loads no file)")
    set_torch_threads(args.torch_threads)
    from sb3_uav.analysis.methods import resolve_heuristic, resolve_model
    from sb3_uav.baselines.planner import BOUND_MAX_EPISODE_LENGTH, aoi_lower_bound
    from sb3_uav.evaluation import evaluate_on_heldout

    notes: list[str] = []
    # The JSON output's description of the policy.
    description: dict[str, Any]
    if args.model is not None:
        # Before the import: refusing a folder or a foreign zip needs no torch.
        problem = model_file_problem(args.model)
        if problem:
            parser.error(f"--model {args.model}: {problem}")
        try:
            method = resolve_model(args.model, trust_model=args.trust_model)
        except (ValueError, FileNotFoundError) as error:
            parser.error(f"--model: {error}")
        if method.trained_config is None:
            # A model saved from Python: the zip names its learner, nothing its scenario.
            config = config_from_args(args, parser)
            given = args.config is not None or args.overrides or args.aoi_weight is not None
            source = "the defaults changed by the command line" if given else "the defaults"
            notes.append(
                f"no run configuration beside {args.model}: learner {method.algo} read from "
                f"the zip; scenario: {source} (the one it was trained on is not recorded)"
            )
        else:
            # The trained scenario, changed only where the command line says so.
            config = config_from_args(args, parser, base=method.trained_config)
        label = f"model {args.model} ({method.algo})"
        description = {"model": str(args.model), "algo": method.algo}
    else:
        config = config_from_args(args, parser)
        method = resolve_heuristic(args.policy, config, seed=args.seed)
        label = f"policy {args.policy}"
        description = {"policy": args.policy}
        if method.kind == "oracle":
            note = cast("SeesState", method.policy).note
            label = f"{label} ({note})"
            description["oracle" if args.policy == "planner" else "planner"] = note
    policy = method.policy
    try:
        # Once: a model against its recorded scenario and this one.
        check = method.check(config)
    except ValueError as error:
        what = f"--model {args.model}" if args.model is not None else f"--policy {args.policy}"
        parser.error(f"{what}: {error}")
    notes.extend(check.notes)
    if method.message_channel is not None:
        notes.append(f"trained with {method.message_channel.describe()}")
    try:
        channel = message_channel_from_args(args, config)
    except ValueError as error:
        parser.error(str(error))
    if channel is not None:
        if check.view == "joint":
            notes.append(f"messages: {channel.describe()}")
            description["message_channel"] = channel.to_dict()
        else:
            notes.append(
                f"no messages: the {check.view} view carries none, so the {channel.describe()} "
                "does not apply; evaluated as it is"
            )
            description["message_channel"] = None
            channel = None
    if method.kind == "oracle":
        _check_planner_time(cast("SeesState", policy), config, args, parser)
    result = evaluate_on_heldout(
        policy,
        config,
        n_episodes=args.episodes,
        seed=args.seed,
        trained_config=method.trained_config,
        progress_bar=not args.no_progress,
        message_channel=channel,
        model_check=check,
    )
    bound = None
    if args.no_bound:
        pass
    elif config.uplink != "tdma":
        # The bound is the TDMA uplink's capacity; the instant uplink has none (planner.py).
        notes.append(NO_BOUND_LINE)
    elif config.episode_length > BOUND_MAX_EPISODE_LENGTH:
        # The exact bound is a MILP of O(T^2) variables (docs/performance.md): minutes at
        # T = 1,000 for an evaluation of seconds.
        notes.append(
            f"the AoI lower bound is skipped for episode_length {config.episode_length} > "
            f"{BOUND_MAX_EPISODE_LENGTH} (its MILP grows as T^2 variables); --no-bound skips it "
            "always"
        )
    else:
        bound = aoi_lower_bound(config)
    if args.json:
        output = {
            **description,
            **result.to_dict(episodes=args.per_episode),
            "notes": notes,
            "lower_bound": None if bound is None else bound.to_dict(),
        }
        print(json.dumps(output, indent=2))
    else:
        for note in notes:
            print(f"note: {note}")
        _print_table(result, title=label)
        if bound is not None:
            print(bound.describe())
    return 0


def _check_planner_time(
    planner: SeesState,
    config: UAVAoIConfig,
    args: argparse.Namespace,
    parser: argparse.ArgumentParser,
) -> None:
    """Print the planner's estimated time (to stderr: ``--json`` keeps stdout for the JSON)
    and refuse one over ``LONG_PLANNER_SECONDS`` without ``--allow-long``."""
    from sb3_uav.baselines.planner import LONG_PLANNER_SECONDS
    from sb3_uav.evaluation import MAX_ENVS_PER_BATCH

    seconds = planner.estimated_seconds(args.episodes, MAX_ENVS_PER_BATCH)
    scenario = f"N={config.num_uavs}, K={config.num_sensors}, T={config.episode_length}"
    estimate = (
        f"{'the planner' if args.policy == 'planner' else args.policy} needs about "
        f"{_duration(seconds)} of CPU for {args.episodes} "
        f"episode{'' if args.episodes == 1 else 's'} at {scenario} (fitted in "
        "docs/performance.md)"
    )
    if seconds > LONG_PLANNER_SECONDS and not args.allow_long:
        parser.error(
            f"--policy {args.policy}: {estimate}, over {_duration(LONG_PLANNER_SECONDS)}: give "
            "--allow-long to run it anyway, or fewer --episodes or a smaller scenario"
        )
    print(f"note: {estimate}", file=sys.stderr, flush=True)


def _duration(seconds: float) -> str:
    """``seconds`` for a person: ``"40 s"``, ``"12 minutes"``, ``"3.5 hours"``."""
    if seconds < 120:
        return f"{seconds:.2g} s" if seconds < 10 else f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} minutes"
    return f"{seconds / 3600:,.1f} hours"


NO_BOUND_LINE = (
    "lower bound: none for uplink='instant' (it bounds the TDMA uplink's capacity; with every "
    "covered SN completing at once, only mean AoI >= 1 holds for every layout)"
)


def _scenario_lines(config: UAVAoIConfig) -> str:
    """The scenario as evaluation tables title it: its name (a built-in one, or the closest
    with what changed), N, K, lambda, T and what a UAV observes."""
    from sb3_uav.scenarios import scenario_label

    return (
        f"scenario {scenario_label(config)}\n"
        f"N={config.num_uavs} UAVs, K={config.num_sensors} SNs, lambda={config.aoi_weight:g}, "
        f"T={config.episode_length}\nobserved: {config.observed_sensors} SNs, "
        f"{config.observed_uavs} UAVs"
    )


def _print_table(result: EvaluationResult, title: str) -> None:
    from rich.console import Console
    from rich.table import Table

    from sb3_uav.evaluation import METRICS, format_metric

    # A zero-width space after each "/" lets a long model path wrap between its folders.
    breakable = title.replace("/", "/\u200b")
    table = Table(
        title=(
            f"{breakable}\nheld-out episodes {result.n_episodes}, seed {result.seed}\n"
            f"{_scenario_lines(result.config)}"
        ),
        caption="± half-width of the 95% Student-t CI",
    )
    table.add_column("metric")
    table.add_column("mean", justify="right")
    table.add_column("± 95% CI", justify="right")
    for name, stats in result.summary().items():
        table.add_row(
            METRICS[name],
            format_metric(name, stats["mean"]),
            f"± {format_metric(name, stats['ci95'])}",
        )
    Console(file=sys.stdout).print(table)


register_subcommand(
    Subcommand(
        name="evaluate",
        help="evaluate a policy over held-out layouts (mean AoI, energy, collisions, return)",
        add_arguments=_add_evaluate_arguments,
        run=_run_evaluate,
    )
)


register_subcommand(TRAIN)


def _add_benchmark_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--preset",
        default="quick",
        metavar="quick|paper|FILE.yaml",
        help="built-in preset or preset YAML file (default quick)",
    )
    parser.add_argument(
        "--out", type=Path, default=Path("results"), help="output folder (default results/)"
    )
    parser.add_argument(
        "--jobs", type=positive_int, default=1, help="runs at once, one process each (default 1)"
    )
    parser.add_argument(
        "--replot",
        action="store_true",
        help="only redraw the figures and table.md from the CSV tables in --out (with "
        "--storage: write the tables and figures of the grid study into --out)",
    )
    parser.add_argument("--list-presets", action="store_true", help="describe the presets")
    parser.add_argument("--device", default="cpu", help="torch device (default cpu)")
    add_torch_threads_argument(parser, "each run (each --jobs worker)")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    overrides = parser.add_argument_group(
        "preset overrides",
        "change the preset's values without a preset file (OUT/preset.yaml and the budget "
        "line record what was overridden), e.g. --preset paper --episodes 2000 --seeds 0 1 "
        "--aoi-weights 0.5 --learners cadtc ddpg --heuristics auction",
    )
    overrides.add_argument(
        "--episodes",
        type=positive_int,
        metavar="N",
        help="training episodes per learner run: env_steps = N x episode_length, the same "
        "for every learner (SB3 timesteps: x num_uavs for the per-agent learners, x 1 for "
        "maddpg/matd3)",
    )
    overrides.add_argument(
        "--seeds", type=non_negative_int, nargs="+", metavar="SEED", help="training seeds"
    )
    overrides.add_argument(
        "--aoi-weights",
        type=float,
        nargs="+",
        metavar="LAMBDA",
        help="the lambda grid, each in [0, 1] (Fig. 3 moves to the closest one if the "
        "preset's is not among them)",
    )
    overrides.add_argument(
        "--learners",
        nargs="*",
        metavar="NAME",
        help=f"learners trained ({', '.join(learner_names())}); none if given without a name",
    )
    overrides.add_argument(
        "--heuristics",
        nargs="*",
        metavar="NAME",
        help=f"heuristics evaluated ({', '.join(sorted(HEURISTICS))}); none if given "
        "without a name",
    )
    overrides.add_argument(
        "--n-envs", type=positive_int, metavar="N", help="env copies per training run"
    )
    overrides.add_argument(
        "--curve-every",
        type=non_negative_int,
        metavar="ENV_STEPS",
        help="env steps between the learning-curve evaluations of Fig. 3 (0: none); a line "
        "at the start says when the budget leaves fewer than two points",
    )
    overrides.add_argument(
        "--config",
        metavar="NAME|FILE.yaml",
        help=f"the scenario: a built-in one ({SCENARIO_NAMES}) or a YAML mapping of "
        "UAVAoIConfig fields without aoi_weight; its values replace the preset's scenario "
        "values (the preset's reward_mode stays unless it sets one)",
    )
    grid = parser.add_argument_group(
        "a grid shared by many workers (Optuna storage, the tuning extra)",
        "the grid's runs are the trials of an Optuna study: every worker started with the same "
        "--preset, --storage and --study-name, on any machine, takes runs until the grid is "
        "done; a killed worker's run is redone by the others (docs/benchmark.md)",
    )
    grid.add_argument(
        "--storage",
        metavar="URL",
        type=non_empty_text,
        help="sqlite:///FILE.db or postgresql://USER:PASSWORD@HOST/DB holding the grid (default: "
        "none, the runs of this call only, with their JSON files in --out/runs)",
    )
    grid.add_argument(
        "--study-name",
        type=non_empty_text,
        help="the grid's study, created or joined (default benchmark-<preset name>)",
    )
    grid.add_argument(
        "--retry-failed",
        action="store_true",
        help="re-queue the runs of the study that failed (raised, or died past --max-retry)",
    )
    add_heartbeat_arguments(grid)


def _run_benchmark(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    from sb3_uav.benchmark.command import run

    set_torch_threads(args.torch_threads)
    return run(args, parser)


register_subcommand(
    Subcommand(
        name="benchmark",
        help="train and evaluate every method over a lambda grid: Fig. 3, Fig. 4, table",
        add_arguments=_add_benchmark_arguments,
        run=_run_benchmark,
    )
)


def _add_transfer_arguments(parser: argparse.ArgumentParser) -> None:
    # Lists are parsed by sb3_uav.analysis.transfer.run, which names what is wrong in them.
    parser.add_argument(
        "--model",
        type=Path,
        action="append",
        default=[],
        metavar="NAME.zip",
        help="a saved model (repeatable); the first one's NAME.yaml gives the scenario",
    )
    add_trust_model_argument(parser, "the --model files")
    parser.add_argument(
        "--num-uavs", default="2,3,5,8,12", metavar="N,...", help="team sizes (default 2,3,5,8,12)"
    )
    parser.add_argument(
        "--num-sensors",
        default="5,10,20,40",
        metavar="K,...",
        help="SN counts (default 5,10,20,40)",
    )
    parser.add_argument(
        "--area-scale",
        metavar="none|sqrt|F,...",
        help="area side per team size: none (the scenario's, default), sqrt (x sqrt(N / N0): "
        "the training area per UAV) or one factor per --num-uavs entry",
    )
    parser.add_argument(
        "--sensors-per-uav",
        type=positive_float,
        metavar="K/N",
        help="SNs per UAV of the density line of the line plot (default: the scenario's K/N)",
    )
    parser.add_argument(
        "--heuristics",
        default="auction,auction-joint,greedy",
        metavar="NAME,...|none",
        help=f"baselines ({', '.join(sorted(HEURISTICS))}; default auction,auction-joint,greedy)",
    )
    parser.add_argument(
        "--episodes",
        type=positive_int,
        default=100,
        help="held-out episodes per point (default 100)",
    )
    parser.add_argument(
        "--seed", type=non_negative_int, default=0, help="evaluation seed (default 0)"
    )
    parser.add_argument(
        "--out", type=Path, required=True, metavar="DIR", help="writes transfer.csv and figures"
    )
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="replace the earlier transfer --out holds (its tables and figures are removed "
        "before the new ones are written); refused without it",
    )
    parser.add_argument("--device", default="cpu", help="torch device (default cpu)")
    add_torch_threads_argument(parser, "the evaluations")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    add_config_arguments(parser)


def _run_transfer(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    from sb3_uav.analysis.transfer import run

    set_torch_threads(args.torch_threads)
    return run(args, parser)


register_subcommand(
    Subcommand(
        name="transfer",
        help="evaluate models and baselines zero-shot over a grid of team sizes x sensor counts",
        add_arguments=_add_transfer_arguments,
        run=_run_transfer,
    )
)

register_subcommand(TUNE)
register_subcommand(COMPARE)


def build_parser() -> argparse.ArgumentParser:
    """The ``sb3-uav`` parser with one sub-parser per registered subcommand."""
    parser = UsageParser(
        prog="sb3-uav",
        description="Multi-UAV Age-of-Information data collection with Stable-Baselines3.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for subcommand in SUBCOMMANDS.values():
        sub = subparsers.add_parser(
            subcommand.name, help=subcommand.help, description=subcommand.help
        )
        subcommand.add_arguments(sub)
        sub.set_defaults(_subcommand=subcommand, _parser=sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``sb3-uav`` with ``argv`` (default ``sys.argv[1:]``); return the exit code.

    Usage errors exit with code 2 through argparse.

    :param argv: the command-line arguments, without the program name.
    """
    try:
        parser = build_parser()
        args, unknown = parser.parse_known_args(argv)
        if unknown:
            # The subcommand's usage, with the closest of its options: argparse would print
            # the top-level usage for an option only a subcommand can misspell.
            args._parser.error(unrecognized_message(args._parser, unknown))
        return args._subcommand.run(args, args._parser)
    except ScenarioTooLarge as error:
        # The scenario fits one copy (config_from_args checks it) but not the batch built.
        print(f"{args._parser.prog}: error: {error}", file=sys.stderr)
        return 1
    except BrokenPipeError:
        # The reader of our output left (`sb3-uav evaluate --json | head`): stop quietly like
        # the shell's tools rather than with a traceback. Python flushes stdout again at
        # exit, so point it at /dev/null first (the recipe of Python's signal docs).
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1


if __name__ == "__main__":
    sys.exit(main())
