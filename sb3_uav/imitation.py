"""Warm start: behaviour cloning of a teacher policy into a learner's actor.

Trained from scratch in the authors' regime, CADTC and DDPG plateau about 10 return points
below the auction heuristic (docs/results.md). A CADTC actor can represent the auction that
each UAV runs on its own joint observation
(:class:`sb3_uav.baselines.heuristics.JointAuctionPolicy`,
``"auction-joint"``), so cloning that rule gives a learner at the heuristic's level in a few
CPU-minutes, from which reinforcement learning can go on.

:func:`pretrain_actor` rolls the teacher out on training layouts (the core's own generator,
seeded apart from the held-out evaluation seeds), records what the *student* observes and
what the *teacher* does, and fits the student's actor to those actions by mean squared error.
While collecting, a random half of the UAVs add Gaussian noise to the teacher's action each
slot, so the data also covers states just off the teacher's path, where the student's own
small errors lead it (DART-style noise injection; without it a cloned policy drifts). The
target actor is set to the fitted actor, so TD learning starts from it.

The teacher may read another view than the student: the centralized ``"auction"`` pools
every UAV's local observation while a DDPG student reads only its own, and the ``"planner"``
oracle reads the whole state. The student then learns what it can of the teacher from its
own input (the planner, imitated from a local observation, is a poor teacher: its targets
depend on SNs the student does not see).

**Keeping the teacher in the TD objective.** Plain TD learning from the cloned actor
drifts away from it (docs/results.md measures the drift). With ``bc_alpha`` set, the actor's
TD3/DDPG objective keeps a cloning term, as TD3+BC (Fujimoto and Gu, 2021) does: the actor
minimises ``-bc_alpha Q(s, pi(s)) / mean|Q| + ||pi(s) - teacher(s)||^2`` over each minibatch,
the teacher's action computed on the minibatch's observations (so the teacher must read the
student's own view: ``auction-joint`` for CADTC; with a critic that sees the global state,
``critic_observation: state``, the part of each observation before the state, which is the
actor's). ``critic_warmup_episodes`` first trains the
critic alone on the cloned actor's data, so that the actor's first TD gradients come from a
critic that has seen its policy rather than from a random one.

Configured as the ``imitation`` section of a learner's hyperparameters (``--hyperparams``,
a benchmark preset's ``hyperparams``, or ``make_model(..., imitation={...})``), validated by
:class:`ImitationSpec`.
"""

from __future__ import annotations

import collections
import copy
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np
import torch as th
from gymnasium.utils import seeding
from stable_baselines3 import TD3
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from tqdm.auto import tqdm

from sb3_uav.baselines.heuristics import HEURISTICS, HeuristicPolicy, make_heuristic
from sb3_uav.envs.batch import UAVAoIBatch
from sb3_uav.envs.config import UAVAoIConfig
from sb3_uav.envs.validation import (
    check_finite_float,
    check_non_negative_int,
    check_positive_int,
)
from sb3_uav.evaluation import EVAL_SEED_OFFSET, check_model, sees_state

# Layouts stepped together while collecting.
_COLLECT_BATCH = 64

BC_REFERENCES = ("teacher", "clone")
"""What the TD3+BC cloning term compares the actor with (:class:`ImitationSpec`)."""


@dataclass(frozen=True)
class ImitationSpec:
    """How :func:`pretrain_actor` warm-starts an actor (the ``imitation`` hyperparameters).

    :param teacher: a baseline of ``sb3_uav.baselines.heuristics.HEURISTICS`` (``"auction-joint"``:
        the decentralized auction on CADTC's input; ``"auction-local"``: the auction each UAV
        runs alone on DDPG's or TD3's input).
    :param episodes: teacher episodes recorded (>= 1), ``episodes * N`` UAV-episodes of
        ``episode_length`` samples each.
    :param gradient_steps: actor updates (>= 1).
    :param batch_size: samples per update (>= 1), drawn with replacement from the recorded
        ``episodes * N * T`` samples. A batch larger than those is **refused**
        (:meth:`check_batch`, before anything is recorded), not capped: it would only repeat
        samples, at a cost in memory and time that grows with it (a batch of 1e11 asks torch
        for 800 GB of indices), and a cap would train with another value than the one the run
        records.
    :param learning_rate: Adam's step size (> 0).
    :param exploration_sigma: std of the Gaussian noise a random half of the UAVs add to the
        teacher's normalised action each slot while recording (>= 0; 0: the teacher's own
        states only).
    :param bc_alpha: weight of the normalised Q term of the actor's TD objective when it keeps
        the cloning term (> 0; TD3+BC's default is 2.5); ``None``: plain TD after the warm
        start.
    :param critic_warmup_episodes: joint episodes at the start of training during which only
        the critic learns (>= 0), counted over all env copies.
    :param dagger_rounds: DAgger rounds after the first fit (>= 0; 0: plain cloning). Each
        round records ``episodes`` more layouts on which the *student's* fitted actor flies
        (a random half of the UAVs adding the ``exploration_sigma`` noise) while the teacher
        labels every visited state, adds them to the data, and fits ``gradient_steps`` more
        updates on all of it (Ross et al., 2011, with the teacher acting only in the first
        round). It corrects the drift of a cloned policy into states the teacher never led
        to; most useful with a teacher of another view than the student's (the planner).
    :param bc_reference: what the cloning term of the TD objective (``bc_alpha``) keeps the
        actor near: ``"teacher"``, the teacher's action on the minibatch (a teacher of the
        student's own view), or ``"clone"``, the action of a frozen copy of the actor as the
        warm start left it (any teacher, the planner included; the copy is saved with the
        run as ``NAME_clone.pth`` so a resumed run keeps it).
    """

    teacher: str = "auction-joint"
    episodes: int = 384
    gradient_steps: int = 3000
    batch_size: int = 1024
    learning_rate: float = 1.0e-3
    exploration_sigma: float = 0.3
    bc_alpha: float | None = None
    critic_warmup_episodes: int = 0
    dagger_rounds: int = 0
    bc_reference: str = "teacher"

    def __post_init__(self) -> None:
        if (
            not isinstance(self.teacher, str)
            or self.teacher not in HEURISTICS
            or self.teacher == "random"
        ):
            choices = sorted(name for name in HEURISTICS if name != "random")
            raise ValueError(f"imitation.teacher must be one of {choices}, got {self.teacher!r}")
        for name in ("episodes", "gradient_steps", "batch_size"):
            check_positive_int(getattr(self, name), f"imitation.{name}")
        check_finite_float(self.learning_rate, "imitation.learning_rate", low=0.0, low_open=True)
        check_non_negative_int(self.critic_warmup_episodes, "imitation.critic_warmup_episodes")
        check_non_negative_int(self.dagger_rounds, "imitation.dagger_rounds")
        if self.bc_reference not in BC_REFERENCES:
            raise ValueError(
                f"imitation.bc_reference must be one of {list(BC_REFERENCES)}, "
                f"got {self.bc_reference!r}"
            )
        if self.bc_alpha is not None:
            try:
                check_finite_float(self.bc_alpha, "imitation.bc_alpha", low=0.0, low_open=True)
            except ValueError:
                raise ValueError(
                    f"imitation.bc_alpha must be a finite number > 0 or null, got {self.bc_alpha!r}"
                ) from None
        check_finite_float(self.exploration_sigma, "imitation.exploration_sigma", low=0.0)

    @property
    def keeps_clone(self) -> bool:
        """Whether the TD objective's cloning term compares the actor with the frozen clone
        (``bc_reference: clone`` with ``bc_alpha`` set): the copy must then exist and be kept."""
        return self.bc_reference == "clone" and self.bc_alpha is not None

    def samples(self, config: UAVAoIConfig) -> int:
        """The (observation, action) pairs recorded on ``config``: ``episodes * N * T``."""
        return self.episodes * config.num_uavs * config.episode_length

    def check_batch(self, config: UAVAoIConfig) -> None:
        """Refuse a ``batch_size`` above the samples recorded on ``config`` (see the class).

        :param config: the scenario the demonstrations are recorded on.
        :raises ValueError: naming both numbers and what to change.
        """
        samples = self.samples(config)
        if self.batch_size > samples:
            raise ValueError(
                f"imitation.batch_size {self.batch_size:,} exceeds the {samples:,} samples it "
                f"draws from (imitation.episodes {self.episodes:,} x N {config.num_uavs} x T "
                f"{config.episode_length}): lower it to at most {samples:,}, or record more "
                "episodes"
            )

    @classmethod
    def from_mapping(cls, values: dict[str, Any]) -> ImitationSpec:
        """The spec of a YAML mapping, with a clear error for an unknown key."""
        if not isinstance(values, dict):
            raise ValueError(f"imitation must be a mapping, got {type(values).__name__}")
        known = {field.name for field in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"imitation: unknown key(s) {unknown}; known: {sorted(known)}")
        return cls(**values)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class ImitationResult:
    """What :func:`pretrain_actor` did.

    :param spec: the settings used.
    :param samples: (observation, action) pairs recorded.
    :param final_loss: mean squared error of the last 100 updates.
    :param cpu_seconds: process CPU time of collecting and fitting.
    """

    spec: ImitationSpec
    samples: int
    final_loss: float
    cpu_seconds: float


def collect_demonstrations(
    teacher: Any,
    student: Any,
    config: UAVAoIConfig,
    episodes: int,
    seed: int,
    exploration_sigma: float,
    progress_bar: bool = False,
    dagger_round: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """``(observations, actions)``: the student's inputs and the teacher's actions, one row
    per UAV-slot, on ``episodes`` training layouts.

    In round 0 the teacher flies. In a DAgger round (``dagger_round >= 1``) the student's
    deterministic actor flies and the teacher only labels the states it visits; each round
    draws its own layouts (from ``(seed, dagger_round)``).

    :param teacher: a heuristic (``predict``) or an oracle (``sees_state``).
    :param student: the model whose inputs are recorded (its view from ``check_model``).
    :param config: the scenario.
    :param episodes: layouts rolled out (>= 1).
    :param seed: seed of the layouts and the noise, in ``[0, EVAL_SEED_OFFSET)`` so that
        no held-out layout is recorded.
    :param exploration_sigma: see :class:`ImitationSpec`.
    :param progress_bar: show a tqdm bar over the slots stepped.
    :param dagger_round: 0 (the teacher flies) or a DAgger round >= 1 (the student flies).
    """
    if not 0 <= seed < EVAL_SEED_OFFSET:
        raise ValueError(f"seed must be in [0, {EVAL_SEED_OFFSET}), got {seed}")
    dagger_round = check_non_negative_int(dagger_round, "dagger_round")
    student_fn = check_model(student, config).observation_fn
    oracle = sees_state(teacher)
    teacher_fn = None if oracle else check_model(teacher, config).observation_fn
    if dagger_round == 0:
        rng, _ = seeding.np_random(seed)
    else:
        rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([seed, dagger_round])))
    num_uavs = config.num_uavs
    observations, actions = [], []
    remaining = int(episodes)
    with tqdm(
        total=-(-remaining // _COLLECT_BATCH) * config.episode_length,
        disable=not progress_bar,
        desc="imitation: record",
        unit="slot",
    ) as bar:
        while remaining > 0:
            batch_size = min(remaining, _COLLECT_BATCH)
            remaining -= batch_size
            core = UAVAoIBatch(config, num_envs=batch_size)
            core.np_random = rng
            local = core.reset()
            for _ in range(config.episode_length):
                student_obs = local if student_fn is None else student_fn(core)
                if oracle:
                    action = teacher.act_on_state(core)
                else:
                    teacher_obs = local if teacher_fn is None else teacher_fn(core)
                    action, _ = teacher.predict(teacher_obs.reshape(batch_size * num_uavs, -1))
                action = np.asarray(action, dtype=np.float32).reshape(batch_size, num_uavs, 2)
                flat_obs = student_obs.reshape(batch_size * num_uavs, -1)
                observations.append(flat_obs)
                actions.append(action.reshape(batch_size * num_uavs, 2))
                if dagger_round > 0:
                    flown, _ = student.predict(flat_obs, deterministic=True)
                    action = np.asarray(flown, dtype=np.float32).reshape(action.shape)
                explores = rng.random((batch_size, num_uavs, 1)) < 0.5
                noise = rng.normal(0.0, exploration_sigma, action.shape) * explores
                local, _, _, _ = core.step(np.clip(action + noise, -1.0, 1.0))
                bar.update(1)
    return (
        np.concatenate(observations).astype(np.float32),
        np.concatenate(actions).astype(np.float32),
    )


class ImitationDiverged(ValueError):
    """The behaviour-cloning fit diverged (its loss is not finite): nothing is trained on."""


def _fit_actor(
    actor: th.nn.Module,
    optimizer: th.optim.Optimizer,
    inputs: th.Tensor,
    labels: th.Tensor,
    spec: ImitationSpec,
    generator: th.Generator,
    recent: collections.deque[float],
    progress_bar: bool,
) -> None:
    """``spec.gradient_steps`` mean-squared-error updates of ``actor`` on minibatches drawn
    with replacement from ``(inputs, labels)``; the losses go to ``recent``."""
    for _ in tqdm(
        range(spec.gradient_steps), disable=not progress_bar, desc="imitation: fit", unit="step"
    ):
        batch = th.randint(0, len(inputs), (spec.batch_size,), generator=generator)
        loss = th.nn.functional.mse_loss(actor(inputs[batch]), labels[batch])
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        recent.append(loss.item())
        if not math.isfinite(recent[-1]):
            # Stop at once: a diverged actor must never reach TD training or a saved model.
            raise ImitationDiverged(
                f"the imitation fit diverged (MSE {recent[-1]} after {len(recent)} updates) "
                f"with imitation.learning_rate = {spec.learning_rate:g}: lower it"
            )


def pretrain_actor(
    model: OffPolicyAlgorithm,
    config: UAVAoIConfig,
    spec: ImitationSpec | None = None,
    seed: int = 0,
    progress_bar: bool = False,
    on_round: Callable[[int, float], None] | None = None,
) -> ImitationResult:
    """Fit ``model``'s actor (and target actor) to ``spec.teacher``'s actions; see the module
    docstring. Works for the per-agent TD3/DDPG learners (CADTC, CADTC-noSC, DDPG, TD3).

    :param model: a TD3/DDPG model on a per-agent view of ``config``.
    :param config: the scenario.
    :param spec: the settings (``None``: the defaults).
    :param seed: seed of the recorded layouts, the noise and the minibatches.
    :param progress_bar: show tqdm bars.
    :param on_round: called after each round's fit (the first one, then each DAgger round)
        with the round and the mean squared error of its last 100 updates, e.g. to evaluate
        the actor as it is then.
    """
    spec = spec if spec is not None else ImitationSpec()
    actor = getattr(getattr(model, "policy", None), "actor", None)
    target = getattr(getattr(model, "policy", None), "actor_target", None)
    shape = model.observation_space.shape
    if actor is None or target is None or shape is None or len(shape) != 1:
        raise ValueError(
            "pretrain_actor needs a TD3/DDPG model on a per-agent view (CADTC, CADTC-noSC, "
            f"DDPG, TD3), got {type(model).__name__} with observations "
            f"{model.observation_space.shape}"
        )
    # Before recording: an impossible batch should cost nothing.
    spec.check_batch(config)
    started = time.process_time()
    teacher = make_heuristic(spec.teacher, config, seed)
    generator = th.Generator().manual_seed(seed)
    optimizer = th.optim.Adam(actor.parameters(), lr=spec.learning_rate)
    recent: collections.deque[float] = collections.deque(maxlen=100)
    inputs = th.empty((0, shape[0]), device=model.device)
    labels = th.empty((0, 2), device=model.device)
    for dagger_round in range(spec.dagger_rounds + 1):
        model.policy.set_training_mode(False)
        observations, actions = collect_demonstrations(
            teacher,
            model,
            config,
            spec.episodes,
            seed,
            spec.exploration_sigma,
            progress_bar,
            dagger_round=dagger_round,
        )
        inputs = th.cat([inputs, th.as_tensor(observations, device=model.device)])
        labels = th.cat([labels, th.as_tensor(actions, device=model.device).clamp(-1.0, 1.0)])
        model.policy.set_training_mode(True)
        _fit_actor(actor, optimizer, inputs, labels, spec, generator, recent, progress_bar)
        if on_round is not None:
            model.policy.set_training_mode(False)
            on_round(dagger_round, float(np.mean(recent)))
    model.policy.set_training_mode(False)
    target.load_state_dict(actor.state_dict())
    return ImitationResult(
        spec=spec,
        samples=len(inputs),
        final_loss=float(np.mean(recent)),
        cpu_seconds=time.process_time() - started,
    )


def frozen_copy(actor: th.nn.Module) -> th.nn.Module:
    """A copy of ``actor`` that no optimizer moves: the ``"clone"`` reference of the cloning
    term (:class:`ImitationSpec`), taken when the warm start is done."""
    reference = copy.deepcopy(actor)
    reference.requires_grad_(False)
    reference.eval()
    return reference


def objective_teacher(
    spec: ImitationSpec, student_view: str, config: UAVAoIConfig
) -> HeuristicPolicy | None:
    """The teacher the TD objective's cloning term asks for an action on each minibatch
    (``bc_alpha`` with ``bc_reference: teacher``), or None where the term has none (no
    ``bc_alpha``, or the clone is its reference).

    The minibatch holds the student's observations, so the teacher must read the student's
    own view. ``sb3_uav.learners.hyperparam_checks`` asks this of a learner's view before
    anything is built, :func:`keep_teacher_in_objective` of the model's.

    :param spec: the ``imitation`` settings.
    :param student_view: the view the student reads (``sb3_uav.vec_env.VIEWS``' names).
    :param config: the scenario.
    :raises ValueError: a teacher of another view (the pooled ``auction`` or the ``planner``
        oracle for CADTC, ``auction-joint`` for DDPG), naming those that fit.
    """
    if spec.bc_alpha is None or spec.keeps_clone:
        return None
    found = make_heuristic(spec.teacher, config)
    if sees_state(found) or check_model(found, config).view != student_view:
        raise ValueError(
            f"imitation.bc_alpha with bc_reference 'teacher' needs a teacher that reads the "
            f"student's own observations, and {spec.teacher!r} does not: use "
            "'auction-joint' for CADTC, 'auction-local' for DDPG or TD3, or bc_reference "
            "'clone' (the cloned actor is the reference)"
        )
    assert isinstance(found, HeuristicPolicy)  # not the planner, which sees the state
    return found


def keep_teacher_in_objective(
    model: TD3,
    config: UAVAoIConfig,
    spec: ImitationSpec,
    reference: th.nn.Module | None = None,
) -> None:
    """Make ``model``'s actor objective TD3+BC's and hold the actor during the critic warm-up.

    SB3's TD3/DDPG actor loss is ``-critic.q1_forward(obs, actor(obs)).mean()`` and nothing
    else calls ``q1_forward``, so this replaces the critic's ``q1_forward`` by one that returns
    ``Q - mean|Q| / bc_alpha * ||a - wanted(obs)||^2`` (the same minimiser as TD3+BC's
    loss), and ``0`` while ``model.num_timesteps`` is within the warm-up (no actor gradient;
    Adam, starting from zero moments, then leaves the actor as it is). ``wanted`` is the
    teacher's action (``bc_reference: teacher``) or ``reference``'s (``bc_reference:
    clone``). The critic's own loss uses ``critic(obs, a)``, unchanged. Not saved with the
    model: :func:`sb3_uav.training.trainer.train` applies it again to a resumed model from the run's
    hyperparameters (and its saved clone); a Python user who loads a model to train it
    further calls this again. :func:`bc_reference_of` returns the reference in use.

    :param model: a TD3/DDPG model; with ``bc_reference: teacher``, on the view
        ``spec.teacher`` reads.
    :param config: the scenario.
    :param spec: the ``imitation`` settings (``bc_alpha``, ``critic_warmup_episodes`` and
        ``bc_reference``).
    :param reference: the frozen actor of ``bc_reference: clone`` (:func:`frozen_copy`);
        required with it when ``bc_alpha`` is set, refused otherwise.
    """
    if spec.bc_alpha is None and spec.critic_warmup_episodes == 0:
        return
    if spec.keeps_clone != (reference is not None):
        raise ValueError(
            "keep_teacher_in_objective needs the warm start's frozen actor as reference exactly "
            f"when imitation.bc_reference is 'clone' and bc_alpha is set (bc_reference "
            f"{spec.bc_reference!r}, bc_alpha {spec.bc_alpha}, reference "
            f"{'given' if reference is not None else 'missing'})"
        )
    teacher = objective_teacher(spec, check_model(model, config).view, config)
    critic = model.critic
    q1_forward = getattr(critic, "td_q1_forward", critic.q1_forward)
    # With a state critic (critic_observation: state) the critic's input, which SB3 hands
    # q1_forward, is the student's observation followed by the global state: the teacher
    # reads the student's observation only. The clone is a copy of the actor, whose own
    # extractor drops the state (sb3_uav.global_state.ObservationPrefixExtractor), so it
    # reads the whole input as the actor does.
    state_size = int(getattr(model.policy, "state_size", 0))
    # SB3 counts one timestep per VecEnv slot; the per-agent views (every learner with an
    # imitation section) have one slot per UAV.
    warmup_timesteps = spec.critic_warmup_episodes * config.episode_length * config.num_uavs

    def regularised_q1_forward(observations: th.Tensor, actions: th.Tensor) -> th.Tensor:
        q_value = q1_forward(observations, actions)
        if model.num_timesteps < warmup_timesteps:
            return q_value * 0.0
        if spec.bc_alpha is None:
            return q_value
        with th.no_grad():
            if reference is not None:
                wanted = reference(observations)
            else:
                assert teacher is not None
                student_view = observations[:, : observations.shape[-1] - state_size]
                teacher_actions, _ = teacher.predict(student_view.cpu().numpy())
                wanted = th.as_tensor(teacher_actions, device=actions.device)
        penalty = ((actions - wanted) ** 2).sum(dim=-1, keepdim=True)
        return q_value - q_value.abs().mean().detach() / spec.bc_alpha * penalty

    # Read back by bc_reference_of (a function attribute: the critic's state dict, which is
    # what SB3 saves of it, never sees it).
    regularised_q1_forward.bc_reference = reference  # type: ignore[attr-defined]
    # Set on the instance: the original method under a name SB3's critic does not declare,
    # and the replacement over the method (which mypy does not let code assign).
    setattr(critic, "td_q1_forward", q1_forward)  # noqa: B010
    setattr(critic, "q1_forward", regularised_q1_forward)  # noqa: B010


def bc_reference_of(model: TD3) -> th.nn.Module | None:
    """The frozen actor the cloning term of ``model``'s objective compares with
    (``bc_reference: clone``), or None (no such term, or the teacher's)."""
    return getattr(getattr(model.critic, "q1_forward", None), "bc_reference", None)
