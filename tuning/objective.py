"""The objective of a study: train a trial's hyperparameters on several seeds, evaluate them.

A trial samples its learner's search space (:mod:`sb3_uav.tuning.samplers`), trains one run
per seed with :func:`sb3_uav.training.trainer.train` and scores the final models on held-out layouts
with the evaluation path every sb3-uav policy uses
(:func:`sb3_uav.evaluation.evaluate_on_heldout`):

- ``single``: the mean held-out return, averaged over the seeds (maximised). Every periodic
  held-out evaluation is reported to the trial (step = timesteps done by the trial so far,
  seeds one after another) so a pruner can stop it; a pruned run ends ``learn()`` at once and
  :class:`optuna.TrialPruned` is raised after it returns, as in Optuna's RL example.
- ``pareto``: ``(mean AoI, mean energy)`` averaged over the seeds (both minimised), with the
  reward's ``aoi_weight`` searched (``tuning/spaces/pareto.yaml``) or taken from a fixed grid.

A NaN/inf (or absurdly large) loss, non-finite parameters or a non-finite evaluation end the
trial as diverged: it fails (its value is NaN) with the reason in its ``fail_reason`` user
attribute, and the study goes on. So does a trial whose budget ends before its first gradient
step (its ``learning_starts`` past the budget, :func:`sb3_uav.training.budget.plan_budget`): it
would
score an untrained network, the same value whatever its other hyperparameters.
"""

from __future__ import annotations

import math
import os
import signal
import socket
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import optuna
from sb3_uav.envs.config import UAVAoIConfig
from sb3_uav.envs.validation import check_non_negative_int, check_positive_int

from sb3_uav.cli_args import VALIDATION_EVAL_SEED, check_device
from sb3_uav.evaluation import EvaluationResult, check_training_seed, evaluate_on_heldout
from sb3_uav.learners.hyperparam_checks import validate_hyperparams
from sb3_uav.learners.registry import (
    default_hyperparams,
    get_learner,
    merge_hyperparams,
    slots_per_env,
)
from sb3_uav.training.budget import plan_budget
from sb3_uav.training.callbacks import DEFAULT_MAX_LOSS, DivergenceGuard, TrainingDiverged
from sb3_uav.training.resume import ResumePlan
from sb3_uav.training.run import RESERVED_HYPERPARAMS, TrainingRun
from sb3_uav.training.trainer import train

from . import OBJECTIVES
from .samplers import SearchSpace, load_space, to_hyperparams

PARETO_TARGETS = ("mean_aoi", "mean_energy")
"""The evaluation metrics a Pareto study minimises, in the order of its objective values."""

_logger = optuna.logging.get_logger(__name__)


class UntrainedBudget(ValueError):
    """A trial whose budget ends before its first gradient step: it fails (value NaN) with
    the reason, rather than score an untrained network."""


@dataclass
class TuningSetup:
    """What every trial of one study shares; ``to_dict`` is stored in the study.

    :param algo: learner name (``sb3_uav.learners.registry.LEARNERS``).
    :param objective: ``"single"`` or ``"pareto"``.
    :param config: the scenario (a Pareto study changes its ``aoi_weight`` per trial).
    :param timesteps: SB3 timesteps per training run.
    :param seeds: training seeds of every trial (the same for all trials, so trials differ
        by their hyperparameters only).
    :param n_envs: env copies per run.
    :param eval_freq: timesteps between the reported held-out evaluations (0: only the final
        one, so nothing to prune on).
    :param eval_episodes: held-out layouts per evaluation.
    :param eval_seed: evaluation seed of the trials' evaluations (layouts from
        ``EVAL_SEED_OFFSET + eval_seed``); default
        :data:`~sb3_uav.cli_args.VALIDATION_EVAL_SEED`, validation layouts that the test
        layouts of the results (seed 0) never share.
    :param hyperparams: fixed changes to the learner's defaults; the parameters of the space
        they set are not searched.
    :param space_file: a search-space YAML replacing ``tuning/spaces/<algo>.yaml``.
    :param aoi_weight_grid: Pareto only: the AoI weights trials cycle through (trial ``n``
        takes ``grid[n % len(grid)]``) instead of searching it; None searches it.
    :param max_loss: a training loss above this ends the trial as diverged.
    :param device: torch device.
    """

    algo: str
    objective: str = "single"
    config: UAVAoIConfig = field(default_factory=UAVAoIConfig)
    timesteps: int = 20_000
    seeds: tuple[int, ...] = (0,)
    n_envs: int = 1
    eval_freq: int = 5_000
    eval_episodes: int = 20
    eval_seed: int = VALIDATION_EVAL_SEED
    hyperparams: dict[str, Any] = field(default_factory=dict)
    space_file: str | None = None
    aoi_weight_grid: tuple[float, ...] | None = None
    max_loss: float = DEFAULT_MAX_LOSS
    device: str = "cpu"

    def __post_init__(self) -> None:
        self.learner = get_learner(self.algo)
        if self.objective not in OBJECTIVES:
            raise ValueError(f"objective must be one of {list(OBJECTIVES)}, got {self.objective!r}")
        self.seeds = tuple(check_training_seed(seed) for seed in self.seeds)
        self.eval_seed = check_non_negative_int(self.eval_seed, "eval_seed")
        if not self.seeds or len(set(self.seeds)) != len(self.seeds):
            raise ValueError(f"seeds must be distinct and at least one, got {list(self.seeds)}")
        self.timesteps = check_positive_int(self.timesteps, "timesteps")
        self.n_envs = check_positive_int(self.n_envs, "n_envs")
        self.eval_episodes = check_positive_int(self.eval_episodes, "eval_episodes")
        self.eval_freq = check_non_negative_int(self.eval_freq, "eval_freq")
        self.device = check_device(self.device)
        if not self.max_loss > 0:
            raise ValueError(f"max_loss must be > 0, got {self.max_loss!r}")
        # The fixed hyperparameters, checked before any trial (each trial's sampled ones are
        # checked by its TrainingRun).
        validate_hyperparams(
            self.algo,
            merge_hyperparams(default_hyperparams(self.algo), self.hyperparams),
            reserved=RESERVED_HYPERPARAMS,
        )
        if self.aoi_weight_grid is not None:
            if self.objective != "pareto":
                raise ValueError("aoi_weight_grid is for the pareto objective only")
            if not self.aoi_weight_grid:
                raise ValueError("aoi_weight_grid must hold at least one weight")
            self.aoi_weight_grid = tuple(float(w) for w in self.aoi_weight_grid)
            for weight in self.aoi_weight_grid:
                self.config.replace(aoi_weight=weight)
        space = load_space(self.algo, self.space_file).without(self.hyperparams)
        if self.objective == "pareto" and self.aoi_weight_grid is None:
            extra = load_space("pareto").parameters
            space = SearchSpace(space.name, space.parameters + extra)
        self.space = space

    @property
    def directions(self) -> list[Literal["minimize", "maximize"]]:
        """Optuna's optimisation directions of the objective values."""
        return ["maximize"] if self.objective == "single" else ["minimize", "minimize"]

    def to_dict(self) -> dict[str, Any]:
        """The settings a resumed or joined study must share (JSON-ready)."""
        return {
            "algo": self.algo,
            "objective": self.objective,
            "scenario": self.config.to_dict(),
            "timesteps": self.timesteps,
            "seeds": list(self.seeds),
            "n_envs": self.n_envs,
            "eval_freq": self.eval_freq,
            "eval_episodes": self.eval_episodes,
            # Only when not 0, as the studies made before the setting existed stored it: one
            # of those (seed 0) resumes with --eval-seed 0, and is refused without it.
            **({"eval_seed": self.eval_seed} if self.eval_seed else {}),
            "hyperparams": self.hyperparams,
            "space": self.space.to_dict(),
            "aoi_weight_grid": None if self.aoi_weight_grid is None else list(self.aoi_weight_grid),
        }

    def trial_settings(
        self, params: dict[str, Any], number: int
    ) -> tuple[dict[str, Any], UAVAoIConfig]:
        """The hyperparameters and scenario of the trial numbered ``number`` with ``params``."""
        sampled, scenario = to_hyperparams(self.space, params)
        if self.aoi_weight_grid is not None:
            scenario["aoi_weight"] = self.aoi_weight_grid[number % len(self.aoi_weight_grid)]
        # The fixed hyperparameters win: the space's parameters they set were not sampled,
        # but a fixed mapping (e.g. a whole action_noise) may sit above sampled keys.
        return merge_hyperparams(sampled, self.hyperparams), self.config.replace(**scenario)


def worker_id() -> str:
    """``host:pid`` of this process, stored in every trial it runs."""
    return f"{socket.gethostname()}:{os.getpid()}"


def trial_dir(log_dir: str | Path, number: int) -> Path:
    """The folder of trial ``number``'s runs and TensorBoard logs inside a study's folder."""
    return Path(log_dir) / f"trial_{number:04d}"


class Objective:
    """``objective(trial)`` for ``study.optimize``: trains and scores one trial.

    :param setup: the study's shared settings.
    :param log_dir: the study's run folder; trial ``n`` writes its models and TensorBoard
        runs under ``log_dir/trial_000n/`` (one ``seed_<s>`` run per seed).
    """

    def __init__(self, setup: TuningSetup, log_dir: str | Path) -> None:
        self.setup = setup
        self.log_dir = Path(log_dir)

    def __call__(self, trial: optuna.Trial) -> float | tuple[float, float]:
        setup = self.setup
        trial.set_user_attr("worker", worker_id())
        params = setup.space.sample(trial)
        hyperparams, config = setup.trial_settings(params, trial.number)
        trial.set_user_attr("hyperparams", hyperparams)
        trial.set_user_attr("aoi_weight", config.aoi_weight)
        folder = trial_dir(self.log_dir, trial.number)
        summaries = []
        try:
            for index, seed in enumerate(setup.seeds):
                summaries.append(self._train_seed(trial, index, seed, hyperparams, config, folder))
        except KeyboardInterrupt as interrupt:
            # Optuna fails the trial and re-raises: say why in the trial itself.
            signum = getattr(interrupt, "signum", signal.SIGINT)
            trial.set_user_attr("fail_reason", f"interrupted by {signal.Signals(signum).name}")
            raise
        except TrainingDiverged as error:
            # A failed trial, not an error of the study: one log line, no traceback, and a
            # NaN value, which Optuna records as a failed trial.
            trial.set_user_attr("fail_reason", f"diverged: {error}")
            _logger.warning(f"Trial {trial.number} diverged: {error}")
            return math.nan if setup.objective == "single" else (math.nan, math.nan)
        except UntrainedBudget as error:
            # Its value would be an untrained network's, the same for any hyperparameters.
            trial.set_user_attr("fail_reason", f"untrained: {error}")
            _logger.warning(f"Trial {trial.number} failed: {error}")
            return math.nan if setup.objective == "single" else (math.nan, math.nan)
        means = {
            metric: float(np.mean([summary[metric]["mean"] for summary in summaries]))
            for metric in summaries[0]
        }
        trial.set_user_attr("seed_returns", [s["episode_return"]["mean"] for s in summaries])
        for metric, value in means.items():
            trial.set_user_attr(metric, value)
        if setup.objective == "single":
            return means["episode_return"]
        first, second = PARETO_TARGETS
        return means[first], means[second]

    def _train_seed(
        self,
        trial: optuna.Trial,
        index: int,
        seed: int,
        hyperparams: dict[str, Any],
        config: UAVAoIConfig,
        folder: Path,
    ) -> dict[str, dict[str, float]]:
        setup = self.setup
        # The study records SB3 timesteps (as studies always have); the run counts env steps.
        per_step = slots_per_env(setup.learner, config)
        env_steps = setup.timesteps // per_step
        run = TrainingRun(
            algo=setup.algo,
            config=config,
            env_steps=env_steps,
            seed=seed,
            n_envs=setup.n_envs,
            hyperparams=hyperparams,
            out=folder / f"seed_{seed}",
            tensorboard_log=str(folder),
            # Trials are not resumed: no periodic checkpoints (nor their replay buffers).
            checkpoint_freq=0,
            eval_freq=setup.eval_freq // per_step,
            eval_episodes=setup.eval_episodes,
            eval_seed=setup.eval_seed,
            device=setup.device,
        )
        untrained = plan_budget(run).untrained_note()
        if untrained is not None:
            raise UntrainedBudget(untrained)
        reporter = _Reporter(
            trial, offset=index * setup.timesteps, report=setup.objective == "single"
        )
        model = train(
            run,
            # A trial's folder is its own (trial numbers are never reused in a study): files
            # there are a dead attempt's, never another run's results.
            plan=ResumePlan.decide(run, overwrite=True),
            progress_bar=False,
            extra_callbacks=[DivergenceGuard(setup.max_loss)],
            on_eval=reporter,
        )
        reporter.raise_if_stopped()
        if reporter.last is None or reporter.last[0] != model.num_timesteps:
            # The final evaluation is checked and reported like the periodic ones, so a
            # pruner can also stop a trial between its seeds.
            reporter(
                model.num_timesteps,
                evaluate_on_heldout(
                    model,
                    config,
                    n_episodes=setup.eval_episodes,
                    seed=setup.eval_seed,
                ),
            )
            reporter.raise_if_stopped()
        assert reporter.last is not None  # the final evaluation was reported, if none before
        return reporter.last[1].summary()


class _Reporter:
    """The ``on_eval`` hook of one seed's run: checks, reports to the trial, asks to prune."""

    def __init__(self, trial: optuna.Trial, offset: int, report: bool) -> None:
        self.trial = trial
        self.offset = offset
        self.report = report
        self.last: tuple[int, EvaluationResult] | None = None
        self.pruned: str | None = None
        self.diverged: str | None = None

    def __call__(self, num_timesteps: int, result: EvaluationResult) -> bool:
        self.last = (num_timesteps, result)
        summary = result.summary()
        for metric in ("episode_return", *PARETO_TARGETS):
            value = summary[metric]["mean"]
            if not math.isfinite(value):
                self.diverged = f"held-out {metric} is {value} after {num_timesteps} timesteps"
                return False
        if not self.report:
            return True
        value = summary["episode_return"]["mean"]
        step = self.offset + num_timesteps
        self.trial.report(value, step)
        if self.trial.should_prune():
            self.pruned = f"pruned at step {step}: held-out mean return {value:.6g}"
            return False
        return True

    def raise_if_stopped(self) -> None:
        """Raise TrainingDiverged or TrialPruned if an evaluation stopped the run."""
        if self.diverged is not None:
            raise TrainingDiverged(self.diverged)
        if self.pruned is not None:
            self.trial.set_user_attr("pruned_reason", self.pruned)
            raise optuna.TrialPruned(self.pruned)
