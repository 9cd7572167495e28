"""Training a learner end to end: env, model, callbacks, checkpoints, resume, outputs.

``train(...)`` is what ``sb3-uav train`` runs. For ``--out models/NAME`` it writes
``models/NAME.zip`` (the final model), ``models/NAME.yaml`` (the full resolved run
configuration: learner, scenario, hyperparameters, seed, budget) and
``models/NAME_checkpoints/`` (periodic model + replay-buffer checkpoints). ``resume=True``
continues from the newest complete checkpoint with its step count, replay buffer and
TensorBoard run; an interrupt (Ctrl-C) writes a checkpoint before stopping.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.vec_env import VecEnv

from envs.batch import UAVAoIBatch
from envs.config import UAVAoIConfig
from envs.uav_aoi.joint_observation import core_joint_observations
from sb3_uav.callbacks import (
    SafeCheckpointCallback,
    UAVEvalCallback,
    UAVMetricsCallback,
    latest_checkpoint,
)
from sb3_uav.evaluation import EvaluationResult, check_training_seed
from sb3_uav.learners import (
    Learner,
    default_hyperparams,
    get_learner,
    merge_hyperparams,
    sb3_kwargs,
)
from sb3_uav.maddpg import make_centralized_vec_env
from sb3_uav.vec_env import make_cadtc_vec_env, make_uav_vec_env

VEC_ENV_FACTORIES: dict[str, Callable[..., VecEnv]] = {
    "local": make_uav_vec_env,
    "joint": make_cadtc_vec_env,
    "centralized": make_centralized_vec_env,
}
"""Observation view -> VecEnv factory ``(config, n_envs=, seed=) -> VecEnv``."""

OBSERVATION_FNS: dict[str, Callable[[UAVAoIBatch], np.ndarray] | None] = {
    "local": None,
    "joint": core_joint_observations,
    # The centralized observation's rows are the local observations: the core's own.
    "centralized": None,
}
"""Observation view -> evaluation input builder (``None``: the core's local observations)."""


def register_view(
    name: str,
    vec_env_factory: Callable[..., VecEnv],
    observation_fn: Callable[[UAVAoIBatch], np.ndarray] | None,
) -> None:
    """Add an observation view (e.g. the centralized one of sb3_uav.maddpg)."""
    VEC_ENV_FACTORIES[name] = vec_env_factory
    OBSERVATION_FNS[name] = observation_fn


@dataclass
class TrainingRun:
    """Everything that defines a training run; ``to_dict`` is the YAML written beside it.

    :param algo: learner name (see ``sb3_uav.learners.LEARNERS``).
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
    :param device: torch device.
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
    device: str = "cpu"

    def __post_init__(self) -> None:
        self.learner: Learner = get_learner(self.algo)
        check_training_seed(self.seed)
        checked = ["timesteps", "n_envs", "eval_episodes"]
        if self.checkpoint_freq is not None:
            checked.append("checkpoint_freq")
        for name in checked:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        # ``out`` is a stem: ``models/ddpg_lam0.5`` keeps its ".5"; only a ".zip" is dropped.
        self.out = Path(self.out)
        if self.out.suffix == ".zip":
            self.out = self.out.with_suffix("")
        self.resolved_hyperparams = merge_hyperparams(
            default_hyperparams(self.algo), self.hyperparams
        )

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
        }


def make_vec_env(learner: Learner, config: UAVAoIConfig, n_envs: int, seed: int) -> VecEnv:
    """The training VecEnv of ``learner``'s observation view."""
    return VEC_ENV_FACTORIES[learner.observation](config, n_envs=n_envs, seed=seed)


def observation_fn_of(learner: Learner) -> Callable[[UAVAoIBatch], np.ndarray] | None:
    """The evaluation input builder of ``learner``'s observation view."""
    return OBSERVATION_FNS[learner.observation]


def slots_per_env(learner: Learner, config: UAVAoIConfig) -> int:
    """VecEnv slots per env copy: N for the per-agent views, 1 for the centralized one."""
    return 1 if learner.observation == "centralized" else config.num_uavs


def build_model(run: TrainingRun, env: VecEnv) -> BaseAlgorithm:
    """A fresh model of ``run``'s learner with its resolved hyperparameters."""
    kwargs = sb3_kwargs(
        run.resolved_hyperparams,
        action_shape=env.action_space.shape,
        env_copies=run.n_envs,
        episode_length=run.config.episode_length,
    )
    return run.learner.algorithm(
        run.learner.policy,
        env,
        seed=run.seed,
        tensorboard_log=run.tensorboard_log,
        device=run.device,
        verbose=0,
        **kwargs,
    )


def train(
    run: TrainingRun,
    resume: bool = False,
    progress_bar: bool = True,
    extra_callbacks: list[BaseCallback] | None = None,
    on_eval: Callable[[int, EvaluationResult], bool] | None = None,
) -> BaseAlgorithm:
    """Train ``run`` (resuming from its newest checkpoint if ``resume``); return the model.

    :param run: what to train.
    :param resume: continue from ``run.checkpoint_dir``'s newest complete checkpoint.
    :param progress_bar: show SB3's progress bar.
    :param extra_callbacks: more callbacks (e.g. an Optuna pruning one).
    :param on_eval: the held-out evaluation's ``on_result`` hook, called with
        ``(num_timesteps, result)`` after each evaluation; returning False stops training
        (how an Optuna trial reports and gets pruned).
    """
    env = make_vec_env(run.learner, run.config, run.n_envs, run.seed)
    checkpoint = latest_checkpoint(run.checkpoint_dir, run.name) if resume else None
    if checkpoint is not None:
        model_path, buffer_path = checkpoint
        model = run.learner.algorithm.load(
            model_path, env=env, device=run.device, tensorboard_log=run.tensorboard_log
        )
        if buffer_path is not None:
            model.load_replay_buffer(buffer_path)
    else:
        model = build_model(run, env)
    run.out.parent.mkdir(parents=True, exist_ok=True)
    run.config_path.write_text(yaml.safe_dump(run.to_dict(), sort_keys=False))

    num_slots = env.num_envs
    callbacks: list[BaseCallback] = [UAVMetricsCallback(slots_per_env(run.learner, run.config))]
    checkpointer = None
    if run.checkpoint_freq is not None:
        checkpointer = SafeCheckpointCallback(
            max(run.checkpoint_freq // num_slots, 1), run.checkpoint_dir, name_prefix=run.name
        )
        callbacks.append(checkpointer)
    if run.eval_freq > 0:
        callbacks.append(
            UAVEvalCallback(
                run.config,
                eval_freq=max(run.eval_freq // num_slots, 1),
                n_eval_episodes=run.eval_episodes,
                observation_fn=observation_fn_of(run.learner),
                best_model_path=run.out.parent / f"{run.name}_best.zip",
                on_result=on_eval,
            )
        )
    callbacks.extend(extra_callbacks or [])
    remaining = run.timesteps - model.num_timesteps
    if remaining > 0:
        try:
            model.learn(
                remaining,
                callback=CallbackList(callbacks),
                progress_bar=progress_bar,
                reset_num_timesteps=checkpoint is None,
                tb_log_name=run.name,
            )
        except KeyboardInterrupt:
            # Nothing is lost: the interrupted run resumes from this checkpoint.
            if checkpointer is not None:
                checkpointer.save_interrupted()
            raise
    model.save(run.model_path)
    return model


def load_run_config(model_path: str | Path) -> dict[str, Any]:
    """The resolved run configuration written beside a trained model (``NAME.yaml``)."""
    model_path = Path(model_path)
    config_path = model_path.parent / f"{model_path.name.removesuffix('.zip')}.yaml"
    if not config_path.exists():
        raise ValueError(
            f"{config_path} not found: sb3-uav writes it beside every model it trains; it "
            "tells which learner and scenario the model belongs to"
        )
    values = yaml.safe_load(config_path.read_text())
    if not isinstance(values, dict) or "algo" not in values or "scenario" not in values:
        raise ValueError(f"{config_path} is not an sb3-uav run configuration")
    return values


def load_model(
    model_path: str | Path, device: str = "cpu"
) -> tuple[BaseAlgorithm, Learner, UAVAoIConfig]:
    """Load a trained model with its learner and scenario (from the YAML beside it)."""
    values = load_run_config(model_path)
    learner = get_learner(values["algo"])
    model = learner.algorithm.load(Path(model_path), device=device)
    return model, learner, UAVAoIConfig.from_dict(values["scenario"])
