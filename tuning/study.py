"""Studies: samplers, pruners, creating or joining a study, running it, and its results.

``open_study`` creates a study or joins the existing one of that name (``load_if_exists``,
so any number of workers and later calls share it) and refuses one made with other settings
(learner, objective, scenario, budget, seeds, space). ``run_study`` runs trials until the
study holds ``n_trials`` finished (complete or pruned) trials over all its workers and
earlier calls, so an interrupted study resumes where it stopped. The results: the best trial
or the Pareto front, CSV tables, the best hyperparameters as a ``sb3-uav train
--hyperparams`` file and the plots (PNG with matplotlib, HTML with plotly).
"""

from __future__ import annotations

import copy
import functools
import importlib.util
import json
import math
import re
import warnings
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import optuna
import yaml
from optuna.pruners import BasePruner
from optuna.samplers import BaseSampler
from optuna.storages import BaseStorage
from optuna.storages._heartbeat import BaseHeartbeat, is_heartbeat_enabled
from optuna.study import MaxTrialsCallback
from optuna.trial import FrozenTrial, TrialState
from sb3_uav.envs.config import UAVAoIConfig

from sb3_uav.files import write_csv, write_text_atomic, write_with
from sb3_uav.learners.hyperparam_checks import validate_hyperparams
from sb3_uav.learners.registry import (
    default_hyperparams,
    get_learner,
    merge_hyperparams,
    slots_per_env,
)
from sb3_uav.training.run import RESERVED_HYPERPARAMS

from . import PRUNERS, SAMPLERS
from .objective import PARETO_TARGETS, Objective, TuningSetup

FINISHED = (TrialState.COMPLETE, TrialState.PRUNED)
"""Trial states counted towards a study's ``n_trials``."""

SETUP_ATTR = "sb3_uav_setup"
"""Study user attribute holding ``TuningSetup.to_dict()``."""

METRIC_NAMES = {"single": ["held-out return"], "pareto": ["mean AoI", "mean energy"]}
"""The names of each objective's values, set on the study for its plots and the dashboard."""

_STUDY_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,127}$")


def make_sampler(
    name: str, seed: int | None = None, multi_objective: bool = False, population_size: int = 50
) -> BaseSampler:
    """The Optuna sampler called ``name`` (one of :data:`SAMPLERS`).

    :param name: ``tpe``, ``random``, ``nsga2`` or ``cmaes``.
    :param seed: the sampler's seed (``--sampler-seed``); None draws one.
    :param multi_objective: whether the study has several objectives (CMA-ES has one).
    :param population_size: NSGA-II's generation size.
    """
    if name not in SAMPLERS:
        raise ValueError(f"unknown sampler {name!r}; choose from {list(SAMPLERS)}")
    with warnings.catch_warnings():
        # multivariate / constant_liar are marked experimental; they are the right choice
        # for correlated RL hyperparameters and for several workers on one study.
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        if name == "tpe":
            return optuna.samplers.TPESampler(seed=seed, multivariate=True, constant_liar=True)
        if name == "random":
            return optuna.samplers.RandomSampler(seed=seed)
        if name == "nsga2":
            if population_size < 2:
                raise ValueError(f"population_size must be >= 2, got {population_size}")
            return optuna.samplers.NSGAIISampler(seed=seed, population_size=population_size)
        if multi_objective:
            raise ValueError(
                "sampler 'cmaes' optimises one objective; use 'nsga2' or 'tpe' for pareto"
            )
        try:
            import cmaes  # noqa: F401  (Optuna's CmaEsSampler imports it on first use)
        except ModuleNotFoundError:
            raise ValueError(
                "sampler 'cmaes' needs the cmaes package: pip install 'sb3-uav[tuning]'"
            ) from None
        # Categorical parameters (net_arch...) fall back to independent sampling.
        return optuna.samplers.CmaEsSampler(seed=seed, warn_independent_sampling=False)


def make_pruner(name: str, n_startup_trials: int = 5, n_warmup_steps: int = 0) -> BasePruner:
    """The Optuna pruner called ``name`` (one of :data:`PRUNERS`).

    :param name: ``median``, ``halving`` or ``none``.
    :param n_startup_trials: median: trials finished before any is pruned.
    :param n_warmup_steps: median: reported steps (timesteps) before a trial may be pruned.
    """
    if name not in PRUNERS:
        raise ValueError(f"unknown pruner {name!r}; choose from {list(PRUNERS)}")
    if name == "median":
        return optuna.pruners.MedianPruner(
            n_startup_trials=n_startup_trials, n_warmup_steps=n_warmup_steps
        )
    if name == "halving":
        return optuna.pruners.SuccessiveHalvingPruner()
    return optuna.pruners.NopPruner()


def default_study_name(setup: TuningSetup) -> str:
    """``<algo>-<objective>``: the study a plain ``sb3-uav tune`` call creates or resumes."""
    return f"{setup.algo}-{setup.objective}"


def check_study_name(name: str) -> str:
    """``name`` if it can name a study and its run folder, else ValueError."""
    if not isinstance(name, str) or not _STUDY_NAME.match(name):
        raise ValueError(
            f"study name must be 1-128 letters, digits, '.', '_' or '-' (it names the run "
            f"folder), starting with a letter or digit; got {name!r}"
        )
    return name


def check_space(setup: TuningSetup) -> None:
    """ValueError unless ``setup`` has something to search and each end of each range and each
    choice (``SearchSpace.probes``) gives hyperparameters and a scenario the learner takes.

    :param setup: the study's shared settings.
    """
    space = setup.space
    if not space.parameters:
        raise ValueError(
            f"nothing to search: the fixed hyperparameters (--hyperparams) set every parameter of "
            f"search space {space.name}: fix fewer of them, or give a --space with others"
        )
    defaults = default_hyperparams(setup.algo)
    for where, params in space.probes():
        try:
            hyperparams, _ = setup.trial_settings(params, 0)
            merged = merge_hyperparams(defaults, hyperparams)
            validate_hyperparams(setup.algo, merged, reserved=RESERVED_HYPERPARAMS)
        except (TypeError, ValueError, ArithmeticError) as error:
            raise ValueError(
                f"search space {space.name} does not fit {setup.algo}: a trial with {where} "
                f"would fail: {error}"
            ) from None


def open_study(
    setup: TuningSetup,
    study_name: str,
    storage: BaseStorage,
    sampler: BaseSampler | None = None,
    pruner: BasePruner | None = None,
) -> optuna.Study:
    """Create study ``study_name`` in ``storage`` or join the existing one.

    A study remembers the setup it was created with; joining it with another setup raises
    ValueError naming the settings that differ (a study must compare like with like). Its
    values are named (:data:`METRIC_NAMES`), so plots and optuna-dashboard say "held-out
    return" rather than "Objective Value".

    :param setup: the study's shared settings.
    :param study_name: see :func:`check_study_name`.
    :param storage: from :func:`sb3_uav.tuning.storage.make_storage`.
    :param sampler: this worker's sampler (workers may use different ones).
    :param pruner: this worker's pruner; ignored by a Pareto study (Optuna prunes
        single-objective studies only).
    """
    check_study_name(study_name)
    check_space(setup)
    if setup.objective == "pareto":
        pruner = optuna.pruners.NopPruner()
    try:
        study = optuna.create_study(
            study_name=study_name,
            storage=storage,
            sampler=sampler,
            pruner=pruner,
            directions=setup.directions,
            load_if_exists=True,
        )
    except ValueError as error:
        raise ValueError(f"study {study_name!r}: {error}") from None
    # JSON round trip: the stored copy has lists for tuples and string keys.
    wanted = json.loads(json.dumps(setup.to_dict()))
    stored = study.user_attrs.get(SETUP_ATTR)
    if stored is None:
        study.set_user_attr(SETUP_ATTR, wanted)
    elif stored != wanted:
        keys = wanted.keys() | stored.keys()
        changed = sorted(key for key in keys if wanted.get(key) != stored.get(key))
        hint = ""
        if "eval_seed" in changed and "eval_seed" not in stored:
            hint = (
                "; it evaluates its trials on seed 0 (made before the validation seed was "
                "the default): pass --eval-seed 0 to resume it"
            )
        raise ValueError(
            f"study {study_name!r} was created with other settings ({', '.join(changed)} "
            f"differ): use the same settings to resume or join it, or another --study-name"
            f"{hint}"
        )
    names = METRIC_NAMES[setup.objective]
    if study.metric_names != names:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            study.set_metric_names(names)
    return study


def fail_stale_trials(study: optuna.Study, retry: bool = True) -> list[FrozenTrial]:
    """Fail the trials of dead workers; return them (an empty list without a heartbeat).

    A stale trial is RUNNING without a heartbeat for the storage's grace period (RDB storages
    with a heartbeat, :func:`sb3_uav.tuning.storage.make_storage`): its worker was killed or lost.
    Optuna fails such trials only when a worker starts a trial, so a study whose last trial
    died would keep it RUNNING forever; ``sb3-uav tune`` calls this at its start and end.

    :param study: the study.
    :param retry: also re-queue each failed trial through the storage's stale-trial callback
        (``RetryHeartbeatStaleTrialCallback``, up to its ``max_retry``): right while the study
        has trials left to run, not once it reached its target (the retry would wait forever).
    """
    storage = study._storage
    if not isinstance(storage, BaseHeartbeat) or not is_heartbeat_enabled(storage):
        return []
    failed = []
    # Optuna's own optuna.storages.fail_stale_trials, with a choice whether to retry and the
    # trials it failed returned.
    for trial_id in storage._get_stale_trial_ids(study._study_id):
        try:
            if storage.set_trial_state_values(trial_id, state=TrialState.FAIL):
                failed.append(storage.get_trial(trial_id))
        except optuna.exceptions.UpdateFinishedTrialError:
            pass  # another worker failed it first
    callback = storage.get_heartbeat_stale_trial_callback()
    if retry and callback is not None:
        for trial in failed:
            callback(study, copy.deepcopy(trial))
    return failed


def finished_trials(study: optuna.Study) -> int:
    """Number of complete or pruned trials of ``study`` (all workers)."""
    return len(study.get_trials(deepcopy=False, states=FINISHED))


class TrialProgress:
    """An Optuna callback printing one line per finished trial of this worker: its number,
    state, value and duration, the study's finished count against the target, and, once a
    trial has finished here, an estimate of the time left at this worker's mean trial time
    (shared by the study's workers, who each run their share).

    :param n_trials: the study's target of finished trials.
    :param workers: processes (or threads) working on the study, for the estimate.
    :param print_fn: where the lines go.
    """

    def __init__(
        self, n_trials: int, workers: int = 1, print_fn: Callable[[str], None] = print
    ) -> None:
        self.n_trials = n_trials
        self.workers = max(1, workers)
        self.print_fn = print_fn
        self.durations: list[float] = []

    def __call__(self, study: optuna.Study, trial: FrozenTrial) -> None:
        seconds = trial.duration.total_seconds() if trial.duration is not None else math.nan
        self.durations.append(seconds)
        if trial.values is None:
            value = "-"
        else:
            value = ", ".join(f"{v:.2f}" for v in trial.values)
        done = finished_trials(study)
        left = max(0, self.n_trials - done)
        known = [d for d in self.durations if math.isfinite(d)]
        estimate = ""
        if left and known:
            eta = left * (sum(known) / len(known)) / self.workers
            estimate = f", about {_duration(eta)} left"
        self.print_fn(
            f"trial {trial.number} {trial.state.name.lower()}: value {value} in "
            f"{_duration(seconds)} ({done}/{self.n_trials} finished{estimate})"
        )


def _duration(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    minutes, secs = divmod(round(seconds), 60)
    hours, minutes = divmod(minutes, 60)
    return f"{hours}h{minutes:02d}m" if hours else f"{minutes}m{secs:02d}s"


def run_study(
    study: optuna.Study,
    objective: Objective | Callable[[optuna.Trial], Any],
    n_trials: int,
    timeout: float | None = None,
    n_jobs: int = 1,
    callbacks: Iterable[Callable[[optuna.Study, FrozenTrial], None]] = (),
) -> int:
    """Run trials until ``study`` holds ``n_trials`` finished ones; return how many ran here.

    Counts the trials of every worker and earlier call: an interrupted study resumes and
    stops at ``n_trials``, and workers sharing a study stop together (each may finish the
    trial it runs, so a study can end a few trials above the target). This call runs at
    most ``n_trials`` minus the finished ones, so failed trials (diverged, killed workers)
    use up its attempts without looping forever. Diverged trials fail, the study goes on;
    any other exception of the objective is a bug and stops it.

    :param study: from :func:`open_study`.
    :param objective: ``trial -> value(s)``.
    :param n_trials: the study's target of finished trials.
    :param timeout: stop starting trials after this many seconds (None: no limit).
    :param n_jobs: trials run in parallel threads of this process.
    :param callbacks: more ``(study, trial)`` callbacks.
    """
    for name, value, minimum in (("n_trials", n_trials, 0), ("n_jobs", n_jobs, 1)):
        if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
            raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    if timeout is not None and not timeout > 0:
        raise ValueError(f"timeout must be > 0 seconds, got {timeout!r}")
    remaining = n_trials - finished_trials(study)
    if remaining <= 0:
        return 0
    ran: list[int] = []
    study.optimize(
        objective,
        n_trials=remaining,
        timeout=timeout,
        n_jobs=n_jobs,
        callbacks=[
            MaxTrialsCallback(n_trials, states=FINISHED),
            lambda _study, trial: ran.append(trial.number),
            *callbacks,
        ],
        gc_after_trial=True,
    )
    return len(ran)


def is_pareto(study: optuna.Study) -> bool:
    """Whether ``study`` has several objectives."""
    return len(study.directions) > 1


def best_trial_summary(study: optuna.Study) -> dict[str, Any]:
    """The best trial of a single-objective study: number, value, params, hyperparameters
    and held-out metrics (ValueError if no trial completed)."""
    trial = _best_trial(study)
    return {
        "trial": trial.number,
        "value": trial.value,
        "params": trial.params,
        "seed_returns": trial.user_attrs.get("seed_returns"),
        **{key: trial.user_attrs.get(key) for key in ("mean_aoi", "mean_energy", "collisions")},
        "hyperparams": trial.user_attrs.get("hyperparams"),
    }


def pareto_rows(study: optuna.Study) -> list[dict[str, Any]]:
    """The Pareto-optimal trials of a Pareto study, one row each, by increasing mean AoI."""
    if not is_pareto(study):
        raise ValueError("pareto_rows needs a multi-objective (--objective pareto) study")
    rows = []
    for trial in study.best_trials:
        row: dict[str, Any] = {
            "trial": trial.number,
            "aoi_weight": trial.user_attrs.get("aoi_weight"),
        }
        row.update(dict(zip(PARETO_TARGETS, trial.values, strict=True)))
        for key in ("episode_return", "collisions", "served"):
            row[key] = trial.user_attrs.get(key)
        row.update({f"param_{name}": value for name, value in trial.params.items()})
        rows.append(row)
    return sorted(rows, key=lambda row: (row["mean_aoi"], row["mean_energy"]))


def state_counts(study: optuna.Study) -> dict[str, int]:
    """Number of trials in each state, e.g. ``{"COMPLETE": 8, "PRUNED": 3, "FAIL": 1}``."""
    counts: dict[str, int] = {}
    for trial in study.get_trials(deepcopy=False):
        counts[trial.state.name] = counts.get(trial.state.name, 0) + 1
    return counts


def write_rows(rows: Sequence[dict[str, Any]], path: str | Path) -> Path:
    """Write ``rows`` (dicts; the union of their keys, first-seen order) as CSV, atomically,
    with lists and mappings as JSON."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_csv(path, [{key: _csv_value(value) for key, value in row.items()} for row in rows])


def trial_rows(study: optuna.Study) -> list[dict[str, Any]]:
    """One row per trial: number, state, value(s), params, reasons, worker, duration."""
    names = ["value"] if not is_pareto(study) else list(PARETO_TARGETS)
    rows = []
    for trial in study.get_trials(deepcopy=False):
        values = trial.values or [None] * len(names)
        row: dict[str, Any] = {"trial": trial.number, "state": trial.state.name}
        row.update(dict(zip(names, values, strict=True)))
        row["aoi_weight"] = trial.user_attrs.get("aoi_weight")
        row.update({f"param_{name}": value for name, value in trial.params.items()})
        for key in ("fail_reason", "pruned_reason", "worker"):
            row[key] = trial.user_attrs.get(key)
        row["retry_of"] = trial.system_attrs.get("failed_trial")
        duration = trial.duration
        row["duration_s"] = None if duration is None else round(duration.total_seconds(), 3)
        rows.append(row)
    return rows


def export_hyperparams(
    study: optuna.Study, path: str | Path, trial_number: int | None = None
) -> list[Path]:
    """Write the best hyperparameters in the format ``sb3-uav train --hyperparams`` reads.

    The file holds the learner's resolved hyperparameters (its defaults, the study's fixed
    ones and the trial's sampled ones) and, in comments, the trial, its score and the
    ``sb3-uav train`` command of its scenario. Single objective: the best trial, at ``path``.
    Pareto: every Pareto-optimal trial, at ``<stem>_trial<N><suffix>`` beside ``path``.
    ``trial_number`` exports that (complete) trial at ``path`` instead.

    :param study: a study run by :func:`run_study`.
    :param path: the YAML file to write.
    :param trial_number: a trial to export instead of the best one(s).
    """
    path = Path(path)
    setup = study.user_attrs.get(SETUP_ATTR)
    if setup is None:
        raise ValueError(f"study {study.study_name!r} was not created by sb3-uav tune")
    if trial_number is not None:
        matches = [t for t in study.get_trials(deepcopy=False) if t.number == trial_number]
        if not matches or matches[0].state != TrialState.COMPLETE:
            raise ValueError(f"study {study.study_name!r} has no complete trial {trial_number}")
        targets = [(matches[0], path)]
    elif is_pareto(study):
        front = study.best_trials
        if not front:
            raise ValueError(f"study {study.study_name!r} has no complete trial to export")
        targets = [(t, path.with_name(f"{path.stem}_trial{t.number}{path.suffix}")) for t in front]
    else:
        targets = [(_best_trial(study), path)]
    written = []
    for trial, target in targets:
        hyperparams = merge_hyperparams(
            default_hyperparams(setup["algo"]), trial.user_attrs["hyperparams"]
        )
        target.parent.mkdir(parents=True, exist_ok=True)
        text = _export_header(study, setup, trial, target) + yaml.safe_dump(
            hyperparams, sort_keys=False
        )
        write_text_atomic(target, text)
        written.append(target)
    return written


def _export_header(
    study: optuna.Study, setup: dict[str, Any], trial: FrozenTrial, path: Path
) -> str:
    if is_pareto(study):
        score = ", ".join(f"{n} {v:.6g}" for n, v in zip(PARETO_TARGETS, trial.values, strict=True))
    else:
        score = f"mean held-out return {trial.value:.6g}"
    scenario = dict(setup["scenario"])
    scenario["aoi_weight"] = trial.user_attrs.get("aoi_weight", scenario["aoi_weight"])
    per_step = slots_per_env(get_learner(setup["algo"]), UAVAoIConfig.from_dict(scenario))
    env_steps = setup["timesteps"] // per_step
    command = " ".join(
        [
            f"sb3-uav train --algo {setup['algo']}",
            *scenario_arguments(scenario),
            f"--env-steps {env_steps}",
            *([f"--n-envs {setup['n_envs']}"] if setup.get("n_envs", 1) != 1 else []),
            f"--hyperparams {path.name} --out models/{study.study_name}-trial{trial.number}",
        ]
    )
    return (
        f"# sb3-uav tune: study {study.study_name!r}, trial {trial.number}: {score}\n"
        f"# over seeds {setup['seeds']}, {env_steps} env steps each. Train with:\n"
        f"#   {command}\n"
    )


def scenario_arguments(scenario: dict[str, Any]) -> list[str]:
    """The ``sb3-uav train`` arguments of a study's scenario: ``--aoi-weight`` and a
    ``--set key=value`` for each other field that differs from the defaults.

    :param scenario: the scenario's fields (``UAVAoIConfig.to_dict``, the setup's
        ``scenario``).
    """
    defaults = UAVAoIConfig().to_dict()
    arguments = ["--aoi-weight", str(scenario["aoi_weight"])]
    for key, value in scenario.items():
        if key != "aoi_weight" and value != defaults.get(key):
            arguments += ["--set", f"{key}={value}"]
    return arguments


def _best_trial(study: optuna.Study) -> FrozenTrial:
    if not study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)):
        raise ValueError(f"study {study.study_name!r} has no complete trial yet")
    return study.best_trial


def write_plots(study: optuna.Study, folder: str | Path) -> tuple[list[Path], list[str]]:
    """Write the study's plots as PNG (matplotlib) and HTML (plotly, if installed).

    Single objective: optimisation history, parameter importances, intermediate values.
    Pareto: the Pareto front and the parameter importances of each objective. A plot the
    study cannot draw yet (e.g. importances need two complete trials) is skipped.

    :param study: the study.
    :param folder: where the files go.
    :return: the files written and one line per plot skipped, with the reason.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    plots: list[tuple[str, str, dict[str, Any]]]
    if is_pareto(study):
        labels = study.metric_names or METRIC_NAMES["pareto"]
        plots = [("pareto_front", "plot_pareto_front", {"target_names": labels})]
        for index, (target, label) in enumerate(zip(PARETO_TARGETS, labels, strict=True)):
            plots.append(
                (
                    f"param_importances_{target}",
                    "plot_param_importances",
                    {"target": _objective_value(index), "target_name": label},
                )
            )
    else:
        label = (study.metric_names or METRIC_NAMES["single"])[0]
        plots = [
            ("optimization_history", "plot_optimization_history", {"target_name": label}),
            ("param_importances", "plot_param_importances", {}),
            ("intermediate_values", "plot_intermediate_values", {}),
        ]
    has_plotly = importlib.util.find_spec("plotly") is not None
    written: list[Path] = []
    skipped: list[str] = []
    if not has_plotly:
        skipped.append("HTML plots: plotly is not installed (pip install 'sb3-uav[tuning]')")
    import matplotlib.pyplot as plt

    for name, function, kwargs in plots:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            # Pareto importances are of minimised targets, which is what PED-ANOVA assumes.
            warnings.filterwarnings("ignore", "PedAnovaImportanceEvaluator computes")
            try:
                axes = getattr(optuna.visualization.matplotlib, function)(study, **kwargs)
            except (ValueError, RuntimeError, ZeroDivisionError) as error:
                skipped.append(f"{name}: {error}")
                continue
            figure = _figure_of(axes)
            png = folder / f"{name}.png"
            write_with(png, functools.partial(figure.savefig, dpi=120, bbox_inches="tight"))
            plt.close(figure)
            written.append(png)
            if has_plotly:
                html = folder / f"{name}.html"
                # One plotly.min.js beside the pages: they open offline.
                getattr(optuna.visualization, function)(study, **kwargs).write_html(
                    html, include_plotlyjs="directory"
                )
                written.append(html)
    return written, skipped


def _objective_value(index: int) -> Callable[[FrozenTrial], float]:
    def value(trial: FrozenTrial) -> float:
        return trial.values[index]

    return value


def _figure_of(axes: Any) -> Any:
    # Some matplotlib plots return one Axes, others an array of them.
    first = axes.flat[0] if hasattr(axes, "flat") else axes
    return first.figure


def _csv_value(value: Any) -> Any:
    if isinstance(value, float) and math.isnan(value):
        return ""
    if isinstance(value, dict | list | tuple):
        return json.dumps(value)
    return value
