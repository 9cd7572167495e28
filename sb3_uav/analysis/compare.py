"""The paired comparison of ``sb3-uav compare``: models and heuristics on the same held-out
layouts, layout by layout.

An *entry* is a named group of *sources*: model zips (the seeds of one recipe) or one heuristic
with its scenario. Each source is evaluated with ``evaluate_on_heldout`` on every *layout set*
(an evaluation seed: ``test`` 0, ``validation`` 1, ``fresh`` 2 by convention); an entry's value
on a layout is the mean over its sources. A *pair* ``A:B`` is the per-layout difference
``A - B``, summarised by its mean and the half-width of its 95% Student-t CI
(``confidence_half_width``). Pairing needs the same layouts and dynamics on both sides: every
scenario field but what a UAV observes (:data:`OBSERVATION_ONLY`) must agree.

This module is pure: parsing of the entry texts, the scenario check, the aggregation and the
outputs (markdown, JSON, CSV rows). Loading models and running the evaluations is
``sb3_uav.cli.compare``'s.
"""

from __future__ import annotations

import difflib
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from sb3_uav.baselines.heuristics import HEURISTICS
from sb3_uav.cli_args import VALIDATION_EVAL_SEED, parse_override
from sb3_uav.envs.config import UAVAoIConfig
from sb3_uav.evaluation import METRIC_DECIMALS, EvaluationResult, confidence_half_width

METRICS = ("episode_return", "mean_aoi", "mean_energy")
"""The metrics compared (``EvaluationResult`` fields): return first, it sorts the entries."""

LAYOUT_SEEDS = {"test": 0, "validation": VALIDATION_EVAL_SEED, "fresh": 2}
"""The conventional layout sets by evaluation seed: ``test`` scores the results,
``validation`` chooses models (``train``'s ``NAME_best.zip``, ``tune``), ``fresh`` is used by
neither. ``--layouts test`` / ``validation`` / ``fresh`` name them without a seed."""

FIXED_LAYOUTS = ("test", "validation")
"""Layout sets whose seed cannot be changed: the names mean those layouts everywhere."""

OBSERVATION_ONLY = ("observed_sensors", "observed_uavs", "reward_mode")
"""Scenario fields that leave the layouts, the dynamics and the score alone: what a UAV
observes, and the reward it is *trained* on (evaluation always scores the team reward and
draws nothing for the difference reward). Entries that differ in other fields are not
paired."""


class CompareError(ValueError):
    """A usage error of a comparison, found before anything is evaluated."""


@dataclass(frozen=True)
class Source:
    """One thing evaluated: a model file or a heuristic in a scenario.

    :param label: how it is shown: the model's path or ``heuristic[changes]``.
    :param config: the scenario it is evaluated in (a model's own training scenario).
    :param heuristic: the heuristic's name, or None for a model.
    :param path: the model file, or None for a heuristic.
    :param trained: whether ``config`` is the model's recorded training scenario.
    """

    label: str
    config: UAVAoIConfig
    heuristic: str | None = None
    path: Path | None = None
    trained: bool = True

    @property
    def key(self) -> tuple[Any, ...]:
        """What makes two sources the same evaluation (the cache's key)."""
        if self.heuristic is not None:
            return ("heuristic", self.heuristic, self.config)
        return ("model", str(Path(str(self.path)).resolve()), self.config)


@dataclass(frozen=True)
class Entry:
    """A named row of the comparison: one or more sources, averaged layout by layout."""

    name: str
    sources: tuple[Source, ...]


@dataclass(frozen=True)
class Summary:
    """Mean and 95% CI half-width of each metric over one layout set's layouts."""

    n_episodes: int
    mean: dict[str, float]
    ci95: dict[str, float]

    @classmethod
    def of(cls, values: Mapping[str, np.ndarray]) -> Summary:
        """The summary of per-layout ``values`` (metric -> array)."""
        return cls(
            n_episodes=len(next(iter(values.values()))),
            mean={metric: float(np.mean(values[metric])) for metric in METRICS},
            ci95={metric: confidence_half_width(values[metric]) for metric in METRICS},
        )

    def to_dict(self) -> dict[str, Any]:
        """``{metric: {mean, ci95}, n_episodes}`` (NaN -> None)."""
        out: dict[str, Any] = {
            metric: {"mean": _finite(self.mean[metric]), "ci95": _finite(self.ci95[metric])}
            for metric in METRICS
        }
        out["n_episodes"] = self.n_episodes
        return out


@dataclass(frozen=True)
class Rank:
    """Spearman's rank correlation of given scores against an entry's models.

    :param entry: the entry's name.
    :param given: one score per model, in the entry's order (e.g. short-budget returns).
    :param sets: layout set -> ``(rho, p value, each model's mean return there)``.
    """

    entry: str
    given: list[float]
    sets: dict[str, tuple[float, float, list[float]]]


@dataclass(frozen=True)
class Comparison:
    """The result: entries sorted by return on the first layout set (best first), pairs.

    :param layouts: layout set -> evaluation seed, in order.
    :param entries: ``(entry, {set: Summary})``, sorted.
    :param sources: ``(entry name, source label, {set: Summary})``, one per entry source.
    :param pairs: ``((a, b), {set: Summary of a - b})``, in the order asked.
    :param ranks: one :class:`Rank` per rank correlation asked.
    """

    layouts: dict[str, int]
    entries: list[tuple[Entry, dict[str, Summary]]]
    sources: list[tuple[str, str, dict[str, Summary]]]
    pairs: list[tuple[tuple[str, str], dict[str, Summary]]]
    ranks: list[Rank] = field(default_factory=list)


# --- parsing -------------------------------------------------------------------------------


def split_top_level(text: str, separator: str) -> list[str]:
    """``text`` split at each ``separator`` outside brackets: ``"a[x=1,y=2],b"`` -> two."""
    parts, depth, start = [], 0, 0
    for index, char in enumerate(text):
        if char == "[":
            depth += 1
        elif char == "]":
            depth = max(depth - 1, 0)
        elif char == separator and depth == 0:
            parts.append(text[start:index])
            start = index + 1
    parts.append(text[start:])
    return parts


def parse_entry(text: str) -> tuple[str, list[str]]:
    """``"NAME=SPEC[,SPEC...]"`` -> ``(NAME, [SPEC, ...])``; a bare ``"SPEC"`` is its own name.

    :raises CompareError: an empty name or spec, or a name with ``:`` (it would break a pair).
    """
    head = split_top_level(text, "=")
    if len(head) == 1:
        name, specs = text.strip(), [text.strip()]
    else:
        name = head[0].strip()
        specs = [spec.strip() for spec in split_top_level("=".join(head[1:]), ",")]
    if not name:
        raise CompareError(f"--entry {text!r}: the name before '=' is empty")
    if ":" in name:
        raise CompareError(f"--entry {text!r}: an entry name cannot hold ':' (--pair A:B splits)")
    if not all(specs):
        raise CompareError(f"--entry {text!r}: an empty spec (two commas, or nothing after '=')")
    return name, specs


def parse_heuristic(spec: str) -> tuple[str, list[str]] | None:
    """``"planner-local[observed_sensors=3]"`` -> ``("planner-local", ["observed_sensors=3"])``
    when the spec names a heuristic (with or without bracketed changes), else None."""
    name, bracket, rest = spec.partition("[")
    if name not in HEURISTICS:
        return None
    if not bracket:
        return name, []
    if not rest.endswith("]") or "[" in rest[:-1] or "]" in rest[:-1]:
        raise CompareError(f"{spec!r}: scenario changes go in one pair of brackets, NAME[F=V,...]")
    return name, [item.strip() for item in rest[:-1].split(",") if item.strip()]


def looks_like_model(spec: str) -> bool:
    """Whether a spec that names no heuristic reads as a model path or glob."""
    return (
        "/" in spec
        or spec.endswith(".zip")
        or any(char in spec for char in "*?")
        or (Path(spec).exists())
    )


def unknown_heuristic(spec: str) -> str:
    """The message for a spec that is neither a heuristic nor a model path."""
    name = spec.partition("[")[0]
    close = difflib.get_close_matches(name, list(HEURISTICS), n=1)
    hint = f"; did you mean {close[0]}?" if close else ""
    return (
        f"{spec!r} is no heuristic ({', '.join(sorted(HEURISTICS))}) and no model file "
        f"(NAME.zip){hint}"
    )


def heuristic_scenario(base: UAVAoIConfig, changes: Sequence[str], spec: str) -> UAVAoIConfig:
    """``base`` with the bracketed ``FIELD=VALUE`` changes of ``spec`` (the ``--set`` parser).

    :raises CompareError: a malformed change, an unknown field or an invalid value.
    """
    values = base.to_dict()
    try:
        for item in changes:
            name, value = parse_override(item, flag=spec)
            values[name] = value
        return UAVAoIConfig.from_dict(values)
    except ValueError as error:
        raise CompareError(str(error)) from None


def heuristic_label(name: str, changes: Sequence[str]) -> str:
    """``name`` with its changes, as the tables show it."""
    return f"{name}[{','.join(changes)}]" if changes else name


def parse_layouts(items: Sequence[str]) -> dict[str, int]:
    """``["test", "fresh=2", ...]`` -> layout set -> evaluation seed (default ``test`` 0).

    :raises CompareError: a malformed item, a name given twice, a re-seeded ``test`` or
        ``validation``, or two names for one seed.
    """
    layouts: dict[str, int] = {}
    for item in items:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep:
            if name not in LAYOUT_SEEDS:
                raise CompareError(
                    f"--layouts {item!r}: give NAME=SEED (a whole number), or one of "
                    f"{', '.join(LAYOUT_SEEDS)} alone"
                )
            seed = LAYOUT_SEEDS[name]
        elif not name or not text.strip().isdigit():
            raise CompareError(f"--layouts takes NAME=SEED (a whole number >= 0), got {item!r}")
        else:
            seed = int(text)
        if name in layouts:
            raise CompareError(f"--layouts: the set {name!r} is given twice")
        if name in FIXED_LAYOUTS and seed != LAYOUT_SEEDS[name]:
            raise CompareError(
                f"--layouts {item!r}: {name} is the layout set of evaluation seed "
                f"{LAYOUT_SEEDS[name]} everywhere; name other layouts otherwise (e.g. "
                f"fresh={seed})"
            )
        same = [other for other, other_seed in layouts.items() if other_seed == seed]
        if same:
            raise CompareError(f"--layouts: {name} and {same[0]} are both evaluation seed {seed}")
        layouts[name] = seed
    return layouts or {"test": LAYOUT_SEEDS["test"]}


def parse_pair(text: str, entries: Sequence[str]) -> tuple[str, str]:
    """``"A:B"`` -> ``(A, B)``, both entry names.

    :raises CompareError: no colon, or a name that is no entry (with the closest).
    """
    first, sep, second = text.partition(":")
    if not sep:
        raise CompareError(f"--pair takes A:B (two entry names), got {text!r}")
    for name in (first, second):
        if name not in entries:
            close = difflib.get_close_matches(name, list(entries), n=1)
            hint = f"did you mean {close[0]}? " if close else ""
            raise CompareError(
                f"--pair {text}: {name!r} is no entry; {hint}entries: {', '.join(entries)}"
            )
    return first, second


def parse_rank(text: str, entries: Mapping[str, Entry]) -> tuple[str, list[float]]:
    """``"NAME=S1,S2,..."`` -> ``(NAME, scores)``: one score per source of entry NAME.

    :raises CompareError: no entry of that name, a score that is no finite number, or another
        count of scores than of sources.
    """
    name, sep, values = text.partition("=")
    if not sep or name not in entries:
        raise CompareError(f"--rank takes ENTRY=SCORE,SCORE,... of an entry, got {text!r}")
    try:
        scores = [float(score) for score in values.split(",")]
    except ValueError:
        raise CompareError(f"--rank {name}: {text!r} are not numbers") from None
    if not all(math.isfinite(score) for score in scores):
        raise CompareError(f"--rank {name}: every score must be finite, got {text!r}")
    count = len(entries[name].sources)
    if len(scores) != count or count < 3:
        raise CompareError(
            f"--rank {name}: {len(scores)} scores for {count} models; give one per model, "
            "at least 3"
        )
    return name, scores


# --- scenario checks -------------------------------------------------------------------------


def scenario_difference(first: UAVAoIConfig, second: UAVAoIConfig) -> list[str]:
    """The fields (but :data:`OBSERVATION_ONLY`) where two scenarios differ, ``F: a against b``."""
    return [
        f"{item.name} {getattr(first, item.name)!r} against {getattr(second, item.name)!r}"
        for item in fields(UAVAoIConfig)
        if item.name not in OBSERVATION_ONLY
        and getattr(first, item.name) != getattr(second, item.name)
    ]


def check_entry(entry: Entry) -> None:
    """Refuse an entry whose sources would see other layouts (their mean would mix them) or
    that holds one source twice (it would weigh double)."""
    first = entry.sources[0]
    keys = [source.key for source in entry.sources]
    for index, source in enumerate(entry.sources):
        if source.key in keys[:index]:
            raise CompareError(f"--entry {entry.name}: {source.label} is given twice")
    for source in entry.sources[1:]:
        differ = scenario_difference(first.config, source.config)
        if differ:
            raise CompareError(
                f"--entry {entry.name}: {first.label} and {source.label} are evaluated on other "
                f"layouts or dynamics ({'; '.join(differ)}): their mean per layout means nothing"
            )


def check_pair(first: Entry, second: Entry) -> None:
    """Refuse to pair entries whose scenarios draw other layouts or dynamics."""
    differ = scenario_difference(first.sources[0].config, second.sources[0].config)
    if differ:
        raise CompareError(
            f"--pair {first.name}:{second.name}: the two are evaluated in scenarios that differ "
            f"in {'; '.join(differ)}, so layout i is not the same layout on both sides "
            f"(only {', '.join(OBSERVATION_ONLY)} may differ)"
        )


# --- running ---------------------------------------------------------------------------------

Evaluate = Callable[[Source, int], EvaluationResult]
"""``evaluate(source, seed)``: the source's result on the layouts of evaluation seed ``seed``."""


def compare(
    entries: Sequence[Entry],
    layouts: Mapping[str, int],
    pairs: Sequence[tuple[str, str]],
    evaluate: Evaluate,
    progress: Callable[[str], None] = lambda line: None,
    ranks: Sequence[tuple[str, list[float]]] = (),
) -> Comparison:
    """Evaluate every source of ``entries`` once per layout set (a source several entries
    share is evaluated once), then summarise the entries and the ``pairs``.

    :param entries: the entries, checked (:func:`check_entry`).
    :param layouts: layout set -> evaluation seed.
    :param pairs: ``(a, b)`` entry names (:func:`check_pair` applied).
    :param evaluate: runs one evaluation.
    :param progress: gets one line per evaluation run (entry, set, seconds).
    :param ranks: ``(entry, short-budget scores)``: Spearman's rank correlation of the scores
        against the entry's per-model mean return on each layout set.
    """
    cache: dict[tuple[Any, ...], dict[str, np.ndarray]] = {}
    per_layout: dict[tuple[str, str], dict[str, np.ndarray]] = {}
    sources: list[tuple[str, str, dict[str, Summary]]] = []
    model_means: dict[tuple[str, str], list[float]] = {}
    for entry in entries:
        by_set: dict[str, list[dict[str, np.ndarray]]] = {}
        for source in entry.sources:
            summaries = {}
            for name, seed in layouts.items():
                key = (*source.key, seed)
                if key not in cache:
                    start = time.perf_counter()
                    result = evaluate(source, seed)
                    cache[key] = {m: np.asarray(getattr(result, m), float) for m in METRICS}
                    progress(
                        f"{entry.name}: {source.label} on {name} (seed {seed}, "
                        f"{result.n_episodes} layouts): {time.perf_counter() - start:.1f} s"
                    )
                by_set.setdefault(name, []).append(cache[key])
                summaries[name] = Summary.of(cache[key])
                model_means.setdefault((entry.name, name), []).append(
                    summaries[name].mean["episode_return"]
                )
            sources.append((entry.name, source.label, summaries))
        for name, results in by_set.items():
            per_layout[entry.name, name] = {
                metric: np.mean([result[metric] for result in results], axis=0)
                for metric in METRICS
            }
    first_set = next(iter(layouts))
    rows = [
        (entry, {name: Summary.of(per_layout[entry.name, name]) for name in layouts})
        for entry in entries
    ]
    rows.sort(key=lambda row: -row[1][first_set].mean["episode_return"])
    paired = [
        (
            (a, b),
            {
                name: Summary.of(
                    {m: per_layout[a, name][m] - per_layout[b, name][m] for m in METRICS}
                )
                for name in layouts
            },
        )
        for a, b in pairs
    ]
    correlations = [
        Rank(entry, scores, {name: _spearman(scores, model_means[entry, name]) for name in layouts})
        for entry, scores in ranks
    ]
    return Comparison(dict(layouts), rows, sources, paired, correlations)


def _spearman(given: list[float], evaluated: list[float]) -> tuple[float, float, list[float]]:
    from scipy import stats

    if len(set(given)) < 2 or len(set(evaluated)) < 2:
        return math.nan, math.nan, evaluated  # a constant ranking: undefined
    result = stats.spearmanr(given, evaluated)
    return float(result.statistic), float(result.pvalue), evaluated


# --- outputs ---------------------------------------------------------------------------------


def _finite(value: float) -> float | None:
    return None if math.isnan(value) else value


def _cell(metric: str, summary: Summary, signed: bool = False) -> str:
    digits = METRIC_DECIMALS[metric]
    mean, ci = summary.mean[metric], summary.ci95[metric]
    width = "n/a" if math.isnan(ci) else f"{ci:.{digits}f}"
    return f"{mean:{'+' if signed else ''}.{digits}f} ± {width}"


def _row(label: str, summaries: Mapping[str, Summary], signed: bool = False) -> str:
    cells = [_cell(m, summaries[s], signed) for s in summaries for m in TABLE_METRICS]
    return f"| {label} | " + " | ".join(cells) + " |"


TABLE_METRICS = ("episode_return", "mean_aoi")
"""The metrics of the markdown tables (the CSV files and the JSON have every metric)."""


def markdown(comparison: Comparison) -> str:
    """The entries table (return and mean AoI ± CI per layout set), the pairs table."""
    sets = list(comparison.layouts)
    episodes = comparison.entries[0][1][sets[0]].n_episodes
    described = ", ".join(f"{name} (seed {seed})" for name, seed in comparison.layouts.items())
    columns = " | ".join(f"{s}: return | {s}: mean AoI" for s in sets)
    rule = "---|---|" * len(sets)
    lines = [
        f"{episodes} held-out layouts per set: {described}; ± half-width of the 95% "
        "Student-t CI; an entry of several models: per layout, the mean over them",
        "",
        f"| entry (models) | {columns} |",
        f"|---|{rule}",
    ]
    for entry, summaries in comparison.entries:
        lines.append(_row(f"{entry.name} ({len(entry.sources)})", summaries))
    if comparison.pairs:
        lines += ["", f"| paired, per layout | {columns} |", f"|---|{rule}"]
        for (a, b), summaries in comparison.pairs:
            lines.append(_row(f"{a} - {b}", summaries, signed=True))
    for rank in comparison.ranks:
        lines.append("")
        for name, (rho, p_value, full) in rank.sets.items():
            lines.append(
                f"rank correlation {rank.entry} ({name}): Spearman {rho:.2f} (p = {p_value:.2f}"
                f", n = {len(full)}); given {rank.given}, evaluated {[round(v, 1) for v in full]}"
            )
    return "\n".join(lines)


def to_json(comparison: Comparison) -> dict[str, Any]:
    """One JSON-friendly object: ``layouts``, ``entries`` and ``pairs`` (and ``ranks``)."""
    return {
        "layouts": comparison.layouts,
        "entries": [
            {
                "name": entry.name,
                "models": [source.label for source in entry.sources],
                "scenario": entry.sources[0].config.to_dict(),
                "sets": {name: summary.to_dict() for name, summary in summaries.items()},
            }
            for entry, summaries in comparison.entries
        ],
        "pairs": [
            {
                "a": a,
                "b": b,
                "sets": {name: summary.to_dict() for name, summary in summaries.items()},
            }
            for (a, b), summaries in comparison.pairs
        ],
        "ranks": [
            {
                "entry": rank.entry,
                "given": rank.given,
                "sets": {
                    name: {"spearman": _finite(rho), "p_value": _finite(p), "evaluated": full}
                    for name, (rho, p, full) in rank.sets.items()
                },
            }
            for rank in comparison.ranks
        ],
    }


def _metric_columns(summary: Summary, suffix: str = "") -> dict[str, Any]:
    row: dict[str, Any] = {"n_episodes": summary.n_episodes}
    for metric in METRICS:
        row[f"{metric}{suffix}"] = summary.mean[metric]
        row[f"{metric}{suffix}_ci95"] = summary.ci95[metric]
    return row


def entry_rows(comparison: Comparison) -> list[dict[str, Any]]:
    """``entries.csv``: one row per entry and layout set, in the table's order."""
    return [
        {
            "entry": entry.name,
            "layouts": name,
            "eval_seed": comparison.layouts[name],
            "models": len(entry.sources),
            **_metric_columns(summary),
            "specs": " ".join(source.label for source in entry.sources),
        }
        for entry, summaries in comparison.entries
        for name, summary in summaries.items()
    ]


def source_rows(comparison: Comparison) -> list[dict[str, Any]]:
    """``models.csv``: one row per model (or heuristic) of each entry and layout set."""
    return [
        {
            "entry": entry,
            "model": label,
            "layouts": name,
            "eval_seed": comparison.layouts[name],
            **_metric_columns(summary),
        }
        for entry, label, summaries in comparison.sources
        for name, summary in summaries.items()
    ]


def pair_rows(comparison: Comparison) -> list[dict[str, Any]]:
    """``pairs.csv``: one row per pair and layout set, the difference A - B."""
    return [
        {
            "a": a,
            "b": b,
            "layouts": name,
            "eval_seed": comparison.layouts[name],
            **_metric_columns(summary, "_diff"),
        }
        for (a, b), summaries in comparison.pairs
        for name, summary in summaries.items()
    ]
