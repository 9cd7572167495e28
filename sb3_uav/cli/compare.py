"""``sb3-uav compare``: models and heuristics paired on the same held-out layouts.

``COMPARE`` is the subcommand ``sb3_uav.cli.commands`` registers. Every input is checked, and every
model loaded and checked against its scenario, before the first evaluation runs; the
comparison itself is ``sb3_uav.analysis.compare``'s::

    sb3-uav compare --entry cadtc='models/cadtc_seed*_best.zip' --entry auction \\
        --entry local3='planner-local[observed_sensors=3]' --pair cadtc:auction \\
        --layouts test --layouts fresh=2 --episodes 100 [--json] [--out DIR]
"""

from __future__ import annotations

import argparse
import glob
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sb3_uav.baselines.heuristics import HEURISTICS
from sb3_uav.cli_args import (
    Subcommand,
    add_config_arguments,
    add_torch_threads_argument,
    add_trust_model_argument,
    config_from_args,
    model_file_problem,
    positive_int,
    set_torch_threads,
)

if TYPE_CHECKING:
    from sb3_uav.analysis.compare import Entry, Source
    from sb3_uav.analysis.methods import Method
    from sb3_uav.envs.config import UAVAoIConfig
    from sb3_uav.evaluation import EvaluationResult, ModelCheck

Resolved = dict[tuple[Any, ...], tuple["Method", "ModelCheck"]]
"""Each source's method and its check in the source's scenario, by source key."""

ZIP_MAGIC = b"PK\x03\x04"
"""How a zip file starts (its first local header)."""


def _add_compare_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--entry",
        action="append",
        default=[],
        required=True,
        metavar="NAME=SPEC[,SPEC...]",
        help="a row (repeatable): model zips (globs allowed; several = the seeds of one "
        "recipe, averaged per layout) or a heuristic "
        f"({', '.join(sorted(HEURISTICS))}), optionally with scenario changes in brackets: "
        "'planner-local[observed_sensors=3]'. A bare SPEC is its own name (--entry auction). "
        "A model runs in its training scenario (NAME.yaml), a heuristic in --config/--set",
    )
    parser.add_argument(
        "--pair",
        action="append",
        default=[],
        metavar="A:B",
        help="the per-layout difference A - B of return and mean AoI, with its 95%% CI "
        "(repeatable); A and B must draw the same layouts (their scenarios may differ only "
        "in what a UAV observes)",
    )
    parser.add_argument(
        "--layouts",
        action="append",
        default=[],
        metavar="NAME=SEED",
        help="a layout set by evaluation seed (repeatable; default: test, seed 0); test, "
        "validation (seed 1) and fresh (seed 2) may be named alone",
    )
    parser.add_argument(
        "--episodes",
        type=positive_int,
        default=100,
        help="held-out layouts per set (default 100)",
    )
    parser.add_argument(
        "--rank",
        action="append",
        default=[],
        metavar="ENTRY=SCORE,...",
        help="Spearman's rank correlation of an entry's models (in order) against these "
        "scores, e.g. their short-budget validation returns (repeatable)",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object instead")
    parser.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        help="also write DIR/entries.csv, DIR/models.csv (each model of each entry) and "
        "DIR/pairs.csv",
    )
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="write into an --out folder that is not empty (replacing those CSV files)",
    )
    parser.add_argument(
        "--allow-long",
        action="store_true",
        help="run the planners even when their estimated time is over 10 minutes",
    )
    add_trust_model_argument(parser, "the model files")
    add_torch_threads_argument(parser, "the evaluations")
    add_config_arguments(parser)


def _run_compare(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    from sb3_uav.analysis import compare as comparison
    from sb3_uav.analysis.compare import CompareError

    try:
        out = _check_out(args.out, args.overwrite)
        layouts = comparison.parse_layouts(args.layouts)
        base = config_from_args(args, parser)
        set_torch_threads(args.torch_threads)
        entries, methods = _entries(args, base)
        names = [entry.name for entry in entries]
        by_name = {entry.name: entry for entry in entries}
        pairs = [comparison.parse_pair(text, names) for text in args.pair]
        for first, second in pairs:
            comparison.check_pair(by_name[first], by_name[second])
        ranks = [comparison.parse_rank(text, by_name) for text in args.rank]
        _check_planner_time(entries, methods, args.episodes * len(layouts), args.allow_long)
        if out is not None:
            try:
                out.mkdir(parents=True, exist_ok=True)
            except OSError as error:
                raise CompareError(f"--out {out}: {error.strerror or error}") from None
    except CompareError as error:
        parser.error(str(error))

    def evaluate(source: Source, seed: int) -> EvaluationResult:
        from sb3_uav.evaluation import evaluate_on_heldout

        method, check = methods[source.key]
        # A heuristic is seeded by the layout set, as `sb3-uav evaluate --policy random
        # --seed S` is; the seed does not change how it reads the scenario checked.
        policy = method.policy_for(source.config, seed)
        return evaluate_on_heldout(
            policy,
            source.config,
            n_episodes=args.episodes,
            seed=seed,
            trained_config=method.trained_config,
            model_check=check,
        )

    def progress(line: str) -> None:
        print(f"compare: {line}", file=sys.stderr, flush=True)

    try:
        result = comparison.compare(entries, layouts, pairs, evaluate, progress, ranks)
    except Exception as error:  # a model that loaded but fails to act: one line, exit 1
        print(f"{parser.prog}: error: evaluation failed: {_one_line(error)}", file=sys.stderr)
        return 1
    if out is not None:
        from sb3_uav.files import write_csv

        write_csv(out / "entries.csv", comparison.entry_rows(result))
        write_csv(out / "models.csv", comparison.source_rows(result))
        if pairs:
            write_csv(out / "pairs.csv", comparison.pair_rows(result))
    if args.json:
        print(json.dumps(comparison.to_json(result), indent=2))
    else:
        print(comparison.markdown(result))
    return 0


def _check_out(out: Path | None, overwrite: bool) -> Path | None:
    from sb3_uav.analysis.compare import CompareError

    if out is None:
        return None
    if out.exists() and not out.is_dir():
        raise CompareError(f"--out {out}: it is a file; name a folder for the CSV files")
    if out.is_dir() and any(out.iterdir()) and not overwrite:
        raise CompareError(
            f"--out {out}: the folder is not empty; give --overwrite to write the CSV files "
            "into it anyway, or name another folder"
        )
    return out


def _entries(args: argparse.Namespace, base: UAVAoIConfig) -> tuple[list[Entry], Resolved]:
    """The entries with their sources, each model loaded and checked once; the methods and
    checks by source key (a heuristic's is built for the check, rebuilt per layout set)."""
    from sb3_uav.analysis.compare import CompareError, Entry, check_entry, parse_entry

    entries: list[Entry] = []
    methods: Resolved = {}
    for text in args.entry:
        name, specs = parse_entry(text)
        if name in (entry.name for entry in entries):
            raise CompareError(f"--entry {name}: the name is given twice")
        if name in HEURISTICS and specs != [name]:
            raise CompareError(
                f"--entry {text}: {name!r} is the name of a heuristic but this entry is "
                f"{','.join(specs)}: name it otherwise"
            )
        sources: list[Source] = []
        for spec in specs:
            sources.extend(_sources(name, spec, base, args.trust_model, methods))
        entry = Entry(name, tuple(sources))
        check_entry(entry)
        entries.append(entry)
    return entries, methods


def _sources(
    entry: str,
    spec: str,
    base: UAVAoIConfig,
    trust_model: bool,
    methods: Resolved,
) -> list[Source]:
    from sb3_uav.analysis.compare import (
        CompareError,
        Source,
        heuristic_label,
        heuristic_scenario,
        looks_like_model,
        parse_heuristic,
        unknown_heuristic,
    )
    from sb3_uav.analysis.methods import resolve_heuristic

    heuristic = parse_heuristic(spec)
    if heuristic is not None:
        name, changes = heuristic
        config = heuristic_scenario(base, changes, f"--entry {entry}: {spec}")
        source = Source(heuristic_label(name, changes), config, heuristic=name)
        if source.key not in methods:
            method = resolve_heuristic(name, config, seed=0, label=source.label)
            methods[source.key] = method, method.check(config)
        return [source]
    if not looks_like_model(spec):
        raise CompareError(f"--entry {entry}: {unknown_heuristic(spec)}")
    found = []
    for path in _model_paths(entry, spec):
        method = _load(entry, path, trust_model)
        trained = method.trained_config
        config = base if trained is None else trained
        if trained is None:
            print(
                f"note: {path} has no NAME.yaml beside it: evaluated in the --config/--set "
                "scenario (the one it was trained on is not recorded)",
                file=sys.stderr,
            )
        source = Source(str(path), config, path=path, trained=trained is not None)
        try:
            methods[source.key] = method, method.check(config)
        except ValueError as error:
            raise CompareError(f"--entry {entry}: {path}: {_one_line(error)}") from None
        found.append(source)
    return found


def _model_paths(entry: str, spec: str) -> list[Path]:
    from sb3_uav.analysis.compare import CompareError

    if glob.has_magic(spec):
        matches = sorted(glob.glob(spec))
        if not spec.endswith(".zip"):
            matches = [match for match in matches if match.endswith(".zip")]
        if not matches:
            raise CompareError(f"--entry {entry}: {spec!r} matches no model file (NAME.zip)")
        return [Path(match) for match in matches]
    path = Path(spec)
    if not path.exists() and not path.with_name(f"{path.name}.zip").exists():
        raise CompareError(f"--entry {entry}: {spec}: there is no model file there")
    return [path]


def _load(entry: str, path: Path, trust_model: bool) -> Method:
    """The model at ``path`` with its recorded training scenario (None: no record), or a
    ``CompareError`` saying why it does not load."""
    from sb3_uav.analysis.compare import CompareError
    from sb3_uav.analysis.methods import resolve_model
    from sb3_uav.files import chosen_run_name
    from sb3_uav.learners.model_files import run_config_path

    where = f"--entry {entry}: {path}"
    problem = model_file_problem(path)
    if problem is not None and problem.startswith("not a zip file"):
        with open(path, "rb") as handle:
            if handle.read(len(ZIP_MAGIC)) == ZIP_MAGIC:
                problem = (
                    "the zip is truncated (it starts as a zip, but the directory at its end "
                    "is missing): copy or download it again"
                )
    if problem is not None:
        raise CompareError(f"{where}: {problem}")
    run = chosen_run_name(path)
    if run is not None and not run_config_path(path).exists():
        raise CompareError(
            f"{where}: the model a run chose on its evaluations, without its run record: "
            f"neither {path.with_suffix('.yaml').name} nor {run}.yaml is beside it, and it "
            "says which learner and scenario the model belongs to (copy it with the zip)"
        )
    try:
        return resolve_model(path, trust_model=trust_model, label=str(path))
    except Exception as error:
        raise CompareError(f"{where} does not load: {_one_line(error)}") from None


def _check_planner_time(
    entries: list[Entry], methods: Resolved, episodes: int, allow_long: bool
) -> None:
    """Print the planners' estimated time (stderr) and refuse one over 10 minutes without
    ``--allow-long``: ``episodes`` is the layouts of every set together."""
    from sb3_uav.analysis.compare import CompareError
    from sb3_uav.baselines.planner import LONG_PLANNER_SECONDS
    from sb3_uav.evaluation import MAX_ENVS_PER_BATCH

    seconds = 0.0
    planners = []
    seen = set()
    for entry in entries:
        for source in entry.sources:
            method = methods[source.key][0]
            if source.key in seen or method.kind != "oracle":
                continue
            seen.add(source.key)
            planners.append(source.label)
            seconds += method.policy.estimated_seconds(episodes, MAX_ENVS_PER_BATCH)
    if not planners:
        return
    estimate = (
        f"the planners ({', '.join(planners)}) need about {seconds:.2g} s of CPU for "
        f"{episodes} layouts (fitted in docs/performance.md)"
    )
    if seconds > LONG_PLANNER_SECONDS and not allow_long:
        raise CompareError(
            f"{estimate}, over {LONG_PLANNER_SECONDS / 60:.0f} minutes: give --allow-long to "
            "run them anyway, or fewer --episodes or --layouts"
        )
    print(f"note: {estimate}", file=sys.stderr, flush=True)


def _one_line(error: BaseException) -> str:
    """``error`` on one line, its type named unless it is a plain ValueError."""
    text = " ".join(str(error).split()) or "(no message)"
    if len(text) > 400:
        text = text[:400] + " ..."
    plain = isinstance(error, ValueError | FileNotFoundError)
    return text if plain else f"{type(error).__name__}: {text}"


COMPARE = Subcommand(
    name="compare",
    help="models and heuristics paired on the same held-out layouts: a table with CIs, "
    "paired differences (markdown, CSV, JSON)",
    add_arguments=_add_compare_arguments,
    run=_run_compare,
)
"""The ``compare`` subcommand (``sb3_uav.cli.commands`` registers it)."""
