"""The training run as one object: learner, scenario, hyperparameters, budget, outputs.

:class:`TrainingRun` is built and validated once (from the CLI, a YAML record or Python
keywords) and frozen; ``to_dict`` is what ``NAME.yaml`` holds beside the model, and
``from_dict`` reads it back to an equal run.
"""

from __future__ import annotations

import contextlib
import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sb3_uav.cli_args import VALIDATION_EVAL_SEED, check_device
from sb3_uav.envs.config import UAVAoIConfig
from sb3_uav.envs.uav_aoi.message_channel import MessageChannel
from sb3_uav.envs.validation import check_int, check_non_negative_int, check_positive_int
from sb3_uav.evaluation import check_training_seed
from sb3_uav.files import BEST_SUFFIX
from sb3_uav.learners.hyperparam_checks import validate_hyperparams
from sb3_uav.learners.registry import (
    Learner,
    default_hyperparams,
    get_learner,
    merge_hyperparams,
    reads_state,
    slots_per_env,
)
from sb3_uav.noise import ActionNoiseSpec
from sb3_uav.vec_env import check_message_channel

if TYPE_CHECKING:
    from sb3_uav.imitation import ImitationSpec

RESUMABLE_SETTINGS = (
    "env_steps",
    "timesteps",
    "checkpoint_freq",
    "eval_freq",
    "eval_episodes",
    "eval_seed",
    "tensorboard_log",
    "device",
)
"""Settings of a run's recorded configuration that a resume may change; any other change
(learner, seed, env copies, hyperparameters, scenario) would continue another run."""


RESERVED_HYPERPARAMS = ("seed", "tensorboard_log", "device", "verbose")
"""SB3 constructor arguments a run sets itself (its own options), never hyperparameters."""


class RunSetupError(ValueError):
    """A run that cannot start as asked: its outputs cannot be written, or resuming it would
    train another run than the recorded one (the message says why and what to do)."""


@dataclass(frozen=True)
class RunFiles:
    """The files of the run that trains to ``--out models/NAME`` (what a run writes, and what
    a resume looks for before any setting is known). Every path is set once, on
    construction: a run reads them as attributes, never recomputing them.

    :param out: the output stem: ``models/ddpg_lam0.5`` keeps its ".5"; only a ".zip" is
        dropped.
    """

    out: Path
    name: str = field(init=False)
    model_path: Path = field(init=False)
    config_path: Path = field(init=False)
    best_model_path: Path = field(init=False)
    """The model the run chose on its evaluations
    (:func:`sb3_uav.learners.model_files.chosen_run_name` reads the run's name back from it)."""
    best_record_path: Path = field(init=False)
    """The record of :attr:`best_model_path`: its held-out return, the env steps it was
    reached at and the run it belongs to (``sb3_uav.training.callbacks.BestModelRecord``),
    which a resume reads back so that a worse model never replaces it."""
    checkpoint_dir: Path = field(init=False)
    clone_path: Path = field(init=False)
    """The frozen warm-start actor of ``imitation.bc_reference: clone`` (its state dict),
    which a resumed run's objective needs again."""

    def __post_init__(self) -> None:
        out = Path(self.out)
        if out.name in ("", ".", ".."):
            # Path("m/") is Path("m"): a trailing separator is the CLI's to refuse.
            raise ValueError(
                f"out {str(self.out)!r} names no run: give models/NAME (NAME.zip, NAME.yaml, "
                "... are written beside it)"
            )
        out = out.with_suffix("") if out.suffix == ".zip" else out
        folder, name = out.parent, out.name
        for attribute, path in (
            ("out", out),
            ("name", name),
            ("model_path", folder / f"{name}.zip"),
            ("config_path", folder / f"{name}.yaml"),
            ("best_model_path", folder / f"{name}{BEST_SUFFIX}.zip"),
            ("best_record_path", folder / f"{name}{BEST_SUFFIX}.json"),
            ("checkpoint_dir", folder / f"{name}_checkpoints"),
            ("clone_path", folder / f"{name}_clone.pth"),
        ):
            object.__setattr__(self, attribute, path)


@dataclass(frozen=True)
class TrainingRun:
    """Everything that defines a training run, checked once on construction and frozen;
    ``to_dict`` is the YAML written beside the model and ``from_dict`` reads it back.

    Budgets and frequencies count **env steps**: one step of one env copy, whatever the
    number of UAVs (12,000 episodes of T = 25 are 300,000 env steps). SB3 counts
    :attr:`timesteps`, one per VecEnv slot per step (:attr:`timesteps_per_env_step` slots per
    env step: N for the per-agent views, 1 for the centralized one).

    :param algo: learner name (see ``sb3_uav.learners.registry.LEARNERS``).
    :param config: the scenario.
    :param env_steps: the training budget in env steps.
    :param seed: training seed, in ``[0, EVAL_SEED_OFFSET)``.
    :param n_envs: env copies (N VecEnv slots each for the per-agent views, 1 centralized).
    :param hyperparams: changes to the learner's defaults (``--hyperparams file.yaml``); an
        ``imitation`` or ``action_noise`` section may be given as its typed spec.
    :param out: output path without suffix (``models/NAME``).
    :param tensorboard_log: TensorBoard folder or None.
    :param checkpoint_freq: env steps between periodic checkpoints (model, replay buffer,
        env RNG state); 0: none (``None``, as older records say it, reads as 0). Off covers
        the periodic ones only: Ctrl-C or SIGTERM still writes one checkpoint before
        stopping, so an interrupted run resumes either way.
    :param eval_freq: env steps between held-out evaluations (0: none).
    :param eval_episodes: held-out layouts per evaluation.
    :param eval_seed: evaluation seed of those evaluations, which choose ``NAME_best.zip``
        (layouts from ``EVAL_SEED_OFFSET + eval_seed``); default
        :data:`~sb3_uav.cli_args.VALIDATION_EVAL_SEED`, the validation layouts that the test
        layouts of the results (seed 0) never share. Always recorded in ``NAME.yaml``; a
        record without it (runs before the default was 1) reads as 0, as they ran.
    :param device: torch device.
    :param message_channel: lost, late or noisy neighbour messages in the training env
        (``--message-loss``, ``--message-delay``, ``--message-noise``), only for a learner
        that reads the joint view (cadtc, cadtc-nosc); recorded in ``NAME.yaml`` when set.
        The held-out evaluations during training see every message.
    """

    algo: str
    config: UAVAoIConfig = field(default_factory=UAVAoIConfig)
    env_steps: int = 40_000
    seed: int = 0
    n_envs: int = 1
    # Runs compare by their resolved hyperparameters, whichever changes gave them.
    hyperparams: dict[str, Any] = field(default_factory=dict, compare=False)
    out: Path = Path("models/run")
    tensorboard_log: str | None = None
    checkpoint_freq: int = 10_000
    eval_freq: int = 5_000
    eval_episodes: int = 20
    eval_seed: int = VALIDATION_EVAL_SEED
    device: str = "cpu"
    message_channel: MessageChannel | None = None
    learner: Learner = field(init=False, repr=False, compare=False)
    """The learner ``algo`` names."""
    resolved_hyperparams: dict[str, Any] = field(init=False, repr=False)
    """The learner's defaults changed by ``hyperparams``, as YAML data (what is recorded)."""
    imitation: ImitationSpec | None = field(init=False, repr=False, compare=False)
    """The warm start's settings, parsed once here: the model build and a resume use this
    object, never the mapping again."""
    action_noise: ActionNoiseSpec | None = field(init=False, repr=False, compare=False)
    """The exploration noise, parsed once here (None for the on-policy learners)."""
    files: RunFiles = field(init=False, repr=False, compare=False)
    """The run's files (those of ``out``)."""
    timesteps_per_env_step: int = field(init=False, repr=False, compare=False)
    """SB3 timesteps per env step: the learner's VecEnv slots per env copy."""
    timesteps: int = field(init=False, repr=False, compare=False)
    """The budget in SB3 timesteps (what ``model.learn`` is given)."""
    name: str = field(init=False, repr=False, compare=False)
    model_path: Path = field(init=False, repr=False, compare=False)
    config_path: Path = field(init=False, repr=False, compare=False)
    best_model_path: Path = field(init=False, repr=False, compare=False)
    best_record_path: Path = field(init=False, repr=False, compare=False)
    checkpoint_dir: Path = field(init=False, repr=False, compare=False)
    clone_path: Path = field(init=False, repr=False, compare=False)
    with_state: bool = field(init=False, repr=False, compare=False)
    """Whether the critic sees the global state (``policy_kwargs.critic_observation:
    state``): the training VecEnv's observations then end with it."""
    model_hyperparams: dict[str, Any] = field(init=False, repr=False, compare=False)
    """The resolved hyperparameters with the parsed sections as their specs, as the model
    build takes them (``make_model`` parses none of them again)."""

    def __post_init__(self) -> None:
        # Frozen: the checked values are set once here, through object.__setattr__.
        def settle(name: str, value: Any) -> None:
            object.__setattr__(self, name, value)

        settle("learner", get_learner(self.algo))
        if self.message_channel is not None and self.message_channel.is_perfect:
            settle("message_channel", None)
        check_message_channel(self.learner, self.message_channel)
        check_training_seed(self.seed)
        settle("seed", int(self.seed))
        settle("eval_seed", check_non_negative_int(self.eval_seed, "eval_seed"))
        settle("env_steps", check_positive_int(self.env_steps, "env_steps"))
        settle("n_envs", check_positive_int(self.n_envs, "n_envs"))
        settle("eval_episodes", check_positive_int(self.eval_episodes, "eval_episodes"))
        settle("eval_freq", check_non_negative_int(self.eval_freq, "eval_freq"))
        # None: "no checkpoints" as runs before 0 said it.
        frequency = 0 if self.checkpoint_freq is None else self.checkpoint_freq
        settle("checkpoint_freq", check_non_negative_int(frequency, "checkpoint_freq"))
        files = RunFiles(self.out)
        settle("files", files)
        settle("out", files.out)
        # Set once: the training path reads them as attributes. RunFiles names the paths (its
        # fields set on construction), so the run copies them rather than naming them again.
        for path_field in dataclasses.fields(RunFiles):
            if not path_field.init:
                settle(path_field.name, getattr(files, path_field.name))
        per_step = slots_per_env(self.learner, self.config)
        settle("timesteps_per_env_step", per_step)
        settle("timesteps", self.env_steps * per_step)
        settle("device", check_device(self.device))
        # A typed section given from Python (an ActionNoiseSpec, an ImitationSpec) is the whole
        # section, as in make_model: it replaces the default one and is recorded as its data.
        typed = {
            key: value.to_dict()
            for key, value in self.hyperparams.items()
            if key in ("action_noise", "imitation") and hasattr(value, "to_dict")
        }
        changes = {key: value for key, value in self.hyperparams.items() if key not in typed}
        resolved = {**merge_hyperparams(default_hyperparams(self.algo), changes), **typed}
        settle("resolved_hyperparams", resolved)
        settle("with_state", reads_state(resolved))
        # Each section is parsed once, here; one that does not parse is left to the check
        # below, which names every problem of the hyperparameters at once.
        specs: dict[str, Any] = {}
        if resolved.get("action_noise") is not None:
            with contextlib.suppress(ValueError, TypeError):
                specs["action_noise"] = ActionNoiseSpec.from_mapping(resolved["action_noise"])
        if resolved.get("imitation") is not None:
            # Imported here: the spec lives with the code that runs it, which needs torch.
            from sb3_uav.imitation import ImitationSpec

            with contextlib.suppress(ValueError, TypeError):
                specs["imitation"] = ImitationSpec.from_mapping(resolved["imitation"])
        # A typo or a bad value in --hyperparams: one message now, nothing built or written.
        validate_hyperparams(self.algo, {**resolved, **specs}, reserved=RESERVED_HYPERPARAMS)
        settle("action_noise", specs.get("action_noise"))
        spec = specs.get("imitation")
        if spec is not None:
            # Checked against the scenario now, not after the model is built.
            spec.check_batch(self.config)
        settle("imitation", spec)
        typed_sections = {"action_noise": self.action_noise, "imitation": spec}
        settle(
            "model_hyperparams",
            {
                **resolved,
                **{key: value for key, value in typed_sections.items() if value is not None},
            },
        )

    def replace(self, **changes: Any) -> TrainingRun:
        """This run with ``changes`` to its fields, checked again."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """The YAML data of the run (``NAME.yaml``); ``timesteps`` is SB3's count of the budget,
        written for reference (``from_dict`` reads ``env_steps``)."""
        return {
            "algo": self.algo,
            "seed": self.seed,
            "env_steps": self.env_steps,
            "timesteps": self.timesteps,
            "n_envs": self.n_envs,
            "device": self.device,
            "checkpoint_freq": self.checkpoint_freq,
            "eval_freq": self.eval_freq,
            "eval_episodes": self.eval_episodes,
            "tensorboard_log": self.tensorboard_log,
            "hyperparams": self.resolved_hyperparams,
            "scenario": self.config.to_dict(),
            "eval_seed": self.eval_seed,
            # Only when set: a run with every message has none (as runs before it).
            **(
                {"message_channel": self.message_channel.to_dict()}
                if self.message_channel is not None
                else {}
            ),
        }

    @classmethod
    def from_dict(cls, values: dict[str, Any], out: str | Path | None = None) -> TrainingRun:
        """The run a ``to_dict`` mapping (a ``NAME.yaml``) records, checked like a new one.

        A record written before the budget counted env steps is converted
        (:func:`upgrade_record`).

        :param values: the recorded mapping.
        :param out: the run's output stem (a record does not hold it; ``NAME.yaml``'s
            ``models/NAME`` when read from a file).
        :raises ValueError: naming the key that is missing, unknown or wrong
            (:class:`RunSetupError` for a field of the wrong type).
        """
        if not isinstance(values, dict) or not isinstance(values.get("algo"), str):
            raise ValueError("a run record is a mapping with the learner name under 'algo'")
        # ``timesteps`` is derived; ``run_id`` names the run (sb3_uav.training.checkpoints).
        known = set(_RECORD_KEYS) | {"timesteps", "run_id"}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"run record: unknown key(s) {unknown}; known: {sorted(known)}")
        _check_record_types(values)
        values = upgrade_record(values)
        if "env_steps" not in values:
            raise ValueError("run record: no budget (env_steps)")
        channel = values.get("message_channel")
        return cls(
            algo=values["algo"],
            config=UAVAoIConfig.from_dict(values.get("scenario") or {}),
            env_steps=values["env_steps"],
            seed=values.get("seed", 0),
            n_envs=values.get("n_envs", 1),
            hyperparams=values.get("hyperparams") or {},
            out=Path(out) if out is not None else Path("models/run"),
            tensorboard_log=values.get("tensorboard_log"),
            checkpoint_freq=values.get("checkpoint_freq", 0),
            eval_freq=values.get("eval_freq", 5_000),
            eval_episodes=values.get("eval_episodes", 20),
            # Runs recorded without it evaluated on seed 0, the default then.
            eval_seed=values.get("eval_seed", 0),
            device=values.get("device", "cpu"),
            message_channel=None if channel is None else MessageChannel.from_dict(channel),
        )


_RECORD_TYPES: dict[str, tuple[tuple[type, ...], str]] = {
    "tensorboard_log": ((str,), "a folder name (a string) or null"),
    "hyperparams": ((dict,), "a mapping of hyperparameters or null"),
    "scenario": ((dict,), "a mapping of UAVAoIConfig fields or null"),
    "run_id": ((str,), "a run id (a string) or null"),
}
"""The record fields whose type nothing else checks, with what each must be (``TrainingRun``
checks the counts, seeds and device as a new run's, ``MessageChannel.from_dict`` the
channel); null is taken for each."""


def _check_record_types(values: dict[str, Any]) -> None:
    """RunSetupError naming the first field of a run record that is of the wrong type, before
    a wrong one becomes a TypeError or AttributeError in what reads it (a ``tensorboard_log``
    of 3, ``hyperparams: x``); a falsy one (``scenario: []``) is no "not given" either.

    :param values: the record's mapping.
    """
    for key, (kinds, what) in _RECORD_TYPES.items():
        value = values.get(key)
        if value is not None and not isinstance(value, kinds):
            raise RunSetupError(
                f"run record field {key!r} must be {what}, got {value!r} ({type(value).__name__})"
            )


def upgrade_record(values: dict[str, Any]) -> dict[str, Any]:
    """A run record in today's units: one written before the budget counted env steps
    (``timesteps`` and the frequencies in SB3 timesteps, no ``env_steps``) gets its budget and
    frequencies in env steps; any other record is returned as it is.

    :param values: a recorded ``NAME.yaml`` mapping (not changed).
    :raises ValueError: an old record whose learner, scenario or counts do not parse.
    """
    if "env_steps" in values or "timesteps" not in values:
        return values
    config = UAVAoIConfig.from_dict(values.get("scenario") or {})
    per_step = slots_per_env(get_learner(str(values.get("algo"))), config)
    upgraded = dict(values)
    upgraded["env_steps"] = check_positive_int(values["timesteps"], "timesteps") // per_step
    if values.get("checkpoint_freq") is not None:
        frequency = check_positive_int(values["checkpoint_freq"], "checkpoint_freq")
        upgraded["checkpoint_freq"] = frequency // per_step
    if "eval_freq" in values:
        frequency = check_int(values["eval_freq"], "eval_freq", minimum=-(2**62))
        upgraded["eval_freq"] = max(frequency, 0) // per_step
    return upgraded


_RECORD_KEYS = (
    "algo",
    "seed",
    "env_steps",
    "n_envs",
    "device",
    "checkpoint_freq",
    "eval_freq",
    "eval_episodes",
    "tensorboard_log",
    "hyperparams",
    "scenario",
    "eval_seed",
    "message_channel",
)
"""The keys of a run record that ``from_dict`` reads."""
