"""What a training budget trains: SB3 collects whole rollouts, and updates only past
``learning_starts``.

SB3's ``learn`` loop collects one rollout at a time and checks the budget between rollouts
only, so it trains the asked budget rounded up to whole rollouts: ``train --env-steps 1000
--n-envs 32`` trains 1,600 env steps (two rollouts of 25 vector steps x 32 copies). An
off-policy learner takes its first gradient step after the first rollout that ends past
``learning_starts``: a budget that ends before it measures an untrained network.
:func:`plan_budget` works both out from a run before anything is built, so ``train`` can say
them at the start and ``tune`` can fail a trial that would train nothing.
"""

from __future__ import annotations

import inspect
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm

if TYPE_CHECKING:
    from sb3_uav.training.run import TrainingRun


@dataclass(frozen=True)
class BudgetPlan:
    """What ``model.learn`` does with a run's budget (counts in env steps).

    :param asked: the budget asked (``--env-steps``).
    :param trained: what is trained: the budget rounded up to whole rollouts.
    :param rollout: env steps per rollout.
    :param rollout_text: the rollout in words, e.g. ``"25 vector steps x 32 copies"``.
    :param first_update: env steps at the first gradient step; None when the budget ends
        before it.
    :param learning_starts: the learner's ``learning_starts`` in env steps (0 on-policy).
    """

    asked: int
    trained: int
    rollout: int
    rollout_text: str
    first_update: int | None
    learning_starts: int

    def rounding_note(self) -> str | None:
        """The line that says the budget is rounded up, or None when it is not."""
        if self.trained == self.asked:
            return None
        return (
            f"the budget of {self.asked:,} env steps trains {self.trained:,}: SB3 collects "
            f"whole rollouts of {self.rollout:,} env steps ({self.rollout_text}) and checks the "
            f"budget between them; --env-steps {self.trained} says so exactly"
        )

    def untrained_note(self) -> str | None:
        """The line that says no gradient step is taken within the budget, or None."""
        if self.first_update is not None:
            return None
        return (
            f"the budget of {self.asked:,} env steps ends before the first gradient step "
            f"(learning_starts {self.learning_starts:,} env steps, then a whole rollout of "
            f"{self.rollout:,}): the network is never trained; raise --env-steps or lower "
            "learning_starts"
        )


def _default(algorithm: type, name: str, fallback: Any) -> Any:
    """The constructor default of ``name`` along ``algorithm``'s classes (MATD3 takes
    ``**kwargs`` down to TD3's)."""
    for cls in algorithm.__mro__:
        init = cls.__dict__.get("__init__")
        if init is None:
            continue
        parameter = inspect.signature(init).parameters.get(name)
        if parameter is not None and parameter.default is not inspect.Parameter.empty:
            return parameter.default
    return fallback


def plan_budget(run: TrainingRun, start_timesteps: int = 0) -> BudgetPlan:
    """What ``run``'s budget trains from ``start_timesteps`` (a resume's step count).

    :param run: the run (its learner, hyperparameters, env copies and scenario).
    :param start_timesteps: the SB3 timesteps already trained.
    """
    per_step = run.timesteps_per_env_step
    slots = run.n_envs * per_step
    hyperparams = run.resolved_hyperparams
    algorithm = run.learner.algorithm
    episode = run.config.episode_length
    if issubclass(algorithm, OnPolicyAlgorithm):
        vector_steps = int(hyperparams.get("n_steps") or _default(algorithm, "n_steps", 2048))
        learning_starts = 0
    else:
        if hyperparams.get("updates_per_episode") is not None:
            frequency, unit = episode, "step"
        else:
            train_freq = hyperparams.get("train_freq") or _default(algorithm, "train_freq", 1)
            if isinstance(train_freq, (list, tuple)):
                frequency, unit = int(train_freq[0]), str(train_freq[1])
            else:
                frequency, unit = int(train_freq), "step"
        # Every copy's episodes end together (a fixed episode length), each slot counting one.
        vector_steps = frequency if unit == "step" else math.ceil(frequency / slots) * episode
        learning_starts = int(
            hyperparams.get("learning_starts", _default(algorithm, "learning_starts", 100))
        )
    rollout = vector_steps * slots
    remaining = max(run.timesteps - start_timesteps, 0)
    trained = start_timesteps + math.ceil(remaining / rollout) * rollout
    # SB3 trains after a rollout once num_timesteps > learning_starts.
    first = start_timesteps + (max(learning_starts - start_timesteps, 0) // rollout + 1) * rollout
    never = start_timesteps <= learning_starts and first > trained
    first_update = None if never else first // per_step
    copies = f"{run.n_envs} cop{'y' if run.n_envs == 1 else 'ies'}"
    return BudgetPlan(
        asked=run.env_steps,
        trained=trained // per_step,
        rollout=rollout // per_step,
        rollout_text=f"{vector_steps} vector steps x {copies}",
        first_update=first_update,
        learning_starts=math.ceil(learning_starts / per_step),
    )
