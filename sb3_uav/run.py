"""The training run as one object: learner, scenario, hyperparameters, budget, outputs.

:class:`TrainingRun` is built and validated once (from the CLI, a YAML record or Python
keywords); ``to_dict`` is what ``NAME.yaml`` holds beside the model.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sb3_uav.envs.config import UAVAoIConfig
from sb3_uav.envs.uav_aoi.message_channel import MessageChannel
from sb3_uav.envs.validation import check_non_negative_int, check_positive_int
from sb3_uav.evaluation import check_training_seed
from sb3_uav.hyperparam_checks import validate_hyperparams
from sb3_uav.registry import Learner, default_hyperparams, get_learner, merge_hyperparams
from sb3_uav.vec_env import check_message_channel

if TYPE_CHECKING:
    from sb3_uav.imitation import ImitationSpec

RESUMABLE_SETTINGS = (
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


@dataclass
class TrainingRun:
    """Everything that defines a training run; ``to_dict`` is the YAML written beside it.

    :param algo: learner name (see ``sb3_uav.registry.LEARNERS``).
    :param config: the scenario.
    :param timesteps: total SB3 timesteps: one per VecEnv slot per step, i.e. agent
        transitions for the per-agent views and joint transitions for the centralized one.
    :param seed: training seed, in ``[0, EVAL_SEED_OFFSET)``.
    :param n_envs: env copies (N VecEnv slots each for the per-agent views, 1 centralized).
    :param hyperparams: changes to the learner's defaults (``--hyperparams file.yaml``).
    :param out: output path without suffix (``models/NAME``).
    :param tensorboard_log: TensorBoard folder or None.
    :param checkpoint_freq: timesteps between checkpoints; ``None``: no checkpoints (an
        interrupted run then cannot resume).
    :param eval_freq: timesteps between held-out evaluations (<= 0: none).
    :param eval_episodes: held-out layouts per evaluation.
    :param eval_seed: evaluation seed of those evaluations (layouts from
        ``EVAL_SEED_OFFSET + eval_seed``); a study tunes on validation layouts (seed 1) that
        the test layouts of the results (seed 0) never share; recorded in ``NAME.yaml`` when
        not 0.
    :param device: torch device.
    :param message_channel: lost, late or noisy neighbour messages in the training env
        (``--message-loss``, ``--message-delay``, ``--message-noise``), only for a learner
        that reads the joint view (cadtc, cadtc-nosc); recorded in ``NAME.yaml`` when set.
        The held-out evaluations during training see every message.
    """

    algo: str
    config: UAVAoIConfig = field(default_factory=UAVAoIConfig)
    timesteps: int = 200_000
    seed: int = 0
    n_envs: int = 1
    hyperparams: dict[str, Any] = field(default_factory=dict)
    out: Path = Path("models/run")
    tensorboard_log: str | None = None
    checkpoint_freq: int | None = 50_000
    eval_freq: int = 25_000
    eval_episodes: int = 20
    eval_seed: int = 0
    device: str = "cpu"
    message_channel: MessageChannel | None = None

    def __post_init__(self) -> None:
        self.learner: Learner = get_learner(self.algo)
        if self.message_channel is not None and self.message_channel.is_perfect:
            self.message_channel = None
        check_message_channel(self.learner, self.message_channel)
        check_training_seed(self.seed)
        self.eval_seed = check_non_negative_int(self.eval_seed, "eval_seed")
        self.timesteps = check_positive_int(self.timesteps, "timesteps")
        self.n_envs = check_positive_int(self.n_envs, "n_envs")
        self.eval_episodes = check_positive_int(self.eval_episodes, "eval_episodes")
        if self.checkpoint_freq is not None:
            self.checkpoint_freq = check_positive_int(self.checkpoint_freq, "checkpoint_freq")
        # ``out`` is a stem: ``models/ddpg_lam0.5`` keeps its ".5"; only a ".zip" is dropped.
        self.out = Path(self.out)
        if self.out.suffix == ".zip":
            self.out = self.out.with_suffix("")
        self.resolved_hyperparams = merge_hyperparams(
            default_hyperparams(self.algo), self.hyperparams
        )
        # A typo or a bad value in --hyperparams: one message now, nothing built or written.
        validate_hyperparams(self.algo, self.resolved_hyperparams, reserved=RESERVED_HYPERPARAMS)
        imitation = self.resolved_hyperparams.get("imitation")
        self.imitation: ImitationSpec | None = None
        """The warm start's settings, parsed once here: the model build and a resume use
        this object, never the mapping again."""
        if imitation is not None:
            # Imported here: the spec lives with the code that runs it, which needs torch.
            from sb3_uav.imitation import ImitationSpec

            self.imitation = ImitationSpec.from_mapping(imitation)
            # Checked against the scenario now, not after the model is built.
            self.imitation.check_batch(self.config)

    @property
    def name(self) -> str:
        return self.out.name

    @property
    def model_path(self) -> Path:
        return self.out.parent / f"{self.out.name}.zip"

    @property
    def config_path(self) -> Path:
        return self.out.parent / f"{self.out.name}.yaml"

    @property
    def checkpoint_dir(self) -> Path:
        return self.out.parent / f"{self.out.name}_checkpoints"

    def to_dict(self) -> dict[str, Any]:
        return {
            "algo": self.algo,
            "seed": self.seed,
            "timesteps": self.timesteps,
            "n_envs": self.n_envs,
            "device": self.device,
            "checkpoint_freq": self.checkpoint_freq,
            "eval_freq": self.eval_freq,
            "eval_episodes": self.eval_episodes,
            "tensorboard_log": self.tensorboard_log,
            "hyperparams": self.resolved_hyperparams,
            "scenario": self.config.to_dict(),
            # Only when not the default, as runs before the setting existed recorded.
            **({"eval_seed": self.eval_seed} if self.eval_seed else {}),
            # Only when set: a run with every message has none (as runs before it).
            **(
                {"message_channel": self.message_channel.to_dict()}
                if self.message_channel is not None
                else {}
            ),
        }
