"""``sb3-uav train``: train a learner with checkpoints, held-out evaluations and TensorBoard
logs. ``TRAIN`` is the subcommand ``sb3_uav.cli.commands`` registers; torch and SB3 load when it
runs.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sb3_uav.cli_args import (
    VALIDATION_EVAL_SEED,
    Subcommand,
    add_budget_arguments,
    add_config_arguments,
    add_message_channel_arguments,
    add_torch_threads_argument,
    add_trust_model_argument,
    config_from_args,
    learner_name,
    learner_names,
    message_channel_from_args,
    non_negative_int,
    positive_int,
    set_torch_threads,
)

if TYPE_CHECKING:
    from sb3_uav.training.resume import RunState
    from sb3_uav.training.run import TrainingRun


RUN_DEFAULTS = {
    "env_steps": 40_000,
    "seed": 0,
    "n_envs": 1,
    "checkpoint_freq": 10_000,
    "eval_freq": 5_000,
    "eval_episodes": 20,
    "eval_seed": VALIDATION_EVAL_SEED,
    "device": "cpu",
    "message_loss": 0.0,
    "message_delay": 0,
    "message_noise": 0.0,
}
"""The settings flags of a new run and their defaults. Their parsed default is None, so a
resume knows which were given: those are compared with the run's record (``NAME.yaml``), the
others are read from it."""


def _add_train_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--algo",
        type=learner_name,
        choices=learner_names(),
        help="the learner (required for a new run; --resume reads it from NAME.yaml)",
    )
    # 40,000 env steps: the former default of 200,000 timesteps of the per-agent learners, N = 5.
    add_budget_arguments(parser, default_env_steps=40_000, per="of the run")
    parser.add_argument(
        "--seed", type=non_negative_int, default=0, help="training seed (default 0)"
    )
    parser.add_argument(
        "--n-envs",
        type=positive_int,
        default=1,
        help="env copies: N VecEnv slots each, 1 for maddpg/matd3 (default 1)",
    )
    parser.add_argument(
        "--hyperparams",
        type=Path,
        metavar="FILE.yaml|tuned",
        help="YAML mapping of SB3 kwargs changing the learner's defaults; 'tuned': the best "
        "trial of the learner's shipped Optuna study (sb3_uav/hyperparams/tuned/)",
    )
    parser.add_argument("--tensorboard-log", metavar="DIR", help="TensorBoard log folder")
    parser.add_argument(
        "--out",
        type=run_stem,
        required=True,
        metavar="models/NAME",
        help="writes NAME.zip, NAME.yaml (resolved config) and NAME_checkpoints/",
    )
    parser.add_argument(
        "--resume",
        action="store_true",
        help="continue from the newest checkpoint of --out that loads (an on-policy learner "
        "from its final model when that is newer), with the settings "
        "recorded in NAME.yaml: `train --out M --resume` needs no other flag (add --env-steps "
        "for a larger budget). Flags given are compared with the record; only --env-steps, "
        "--checkpoint-freq, --eval-freq, --eval-episodes, --eval-seed, --tensorboard-log and "
        "--device may change. An --out that holds no run is refused: drop --resume to start one",
    )
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="replace the run --out holds (its NAME.zip, NAME.yaml, NAME_best.zip, "
        "NAME_best.json and checkpoints are removed first); without it a fresh run to a used "
        "--out is refused",
    )
    parser.add_argument(
        "--resume-without-buffer",
        action="store_true",
        help="with --resume: resume a checkpoint whose replay buffer is missing with an empty "
        "buffer instead of refusing it",
    )
    add_trust_model_argument(parser, "the checkpoints --resume reads")
    parser.add_argument(
        "--checkpoint-freq",
        type=non_negative_int,
        default=10_000,
        help="env steps between checkpoints (model + replay buffer; default 10000); 0: no "
        "periodic checkpoints (Ctrl-C or SIGTERM still writes one, so the run can resume)",
    )
    parser.add_argument(
        "--eval-freq",
        type=non_negative_int,
        default=5_000,
        help="env steps between held-out evaluations, 0 for none (default 5000)",
    )
    parser.add_argument(
        "--eval-episodes",
        type=positive_int,
        default=20,
        help="held-out layouts per evaluation (default 20)",
    )
    parser.add_argument(
        "--eval-seed",
        type=non_negative_int,
        default=VALIDATION_EVAL_SEED,
        help="evaluation seed of those evaluations, which choose NAME_best.zip (layouts from "
        f"EVAL_SEED_OFFSET + seed; default {VALIDATION_EVAL_SEED}: the validation layouts, "
        "apart from the test layouts of `evaluate --seed 0` that results are scored on)",
    )
    parser.add_argument("--device", default="cpu", help="torch device (default cpu)")
    add_torch_threads_argument(parser, "the training")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    parser.add_argument(
        "--quiet", action="store_true", help="print no line per held-out evaluation"
    )
    add_config_arguments(parser)
    add_message_channel_arguments(
        parser,
        "Here the training env's channel (recorded in NAME.yaml; the held-out evaluations "
        "during training see every message); refused for a learner without messages.",
    )
    # None: not given (RUN_DEFAULTS holds a new run's values; a resume reads the record's).
    parser.set_defaults(**dict.fromkeys(RUN_DEFAULTS))


def run_stem(text: str) -> Path:
    """The ``--out`` of a run: ``models/NAME``, the stem of the files written beside it
    (``models/NAME.zip``, ``NAME.yaml``, ``NAME_checkpoints/``), never a folder: ``''``,
    ``.``, ``..`` (hidden ``.zip`` files, ``...zip``), a trailing separator (``m/`` writes
    ``m.zip`` beside the folder) and an existing folder are refused."""
    hint = "--out names a run's files (models/NAME writes models/NAME.zip, NAME.yaml, ...)"
    stem = Path(text)
    if text and (text.endswith(("/", os.sep)) or stem.is_dir()):
        raise argparse.ArgumentTypeError(
            f"{text!r} is a folder: {hint}; give {os.path.join(text, 'NAME')} for a run inside it"
        )
    if stem.name in ("", ".", ".."):
        raise argparse.ArgumentTypeError(f"{text!r} names no run: {hint}")
    return stem


def _run_train(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    import logging
    import signal

    import yaml

    from sb3_uav.files import ResultWriteError
    from sb3_uav.imitation import ImitationDiverged
    from sb3_uav.learners.model_zip import CloneFileError
    from sb3_uav.training.callbacks import EvaluationPrinter, TrainingDiverged
    from sb3_uav.training.resume import ResumePlan, RunState
    from sb3_uav.training.run import RunSetupError
    from sb3_uav.training.trainer import TrainingInterrupted, check_output_folders, train

    set_torch_threads(args.torch_threads)
    # The run's files, read once: the record builds the run, and the plan decides from them.
    state = RunState.read(args.out)
    try:
        run = _run_of_args(args, parser, state)
    except (ValueError, OSError, yaml.YAMLError) as error:
        parser.error(str(error))
    if args.resume_without_buffer and not args.resume:
        parser.error("--resume-without-buffer goes with --resume")
    if args.trust_model and not args.resume:
        parser.error("--trust-model goes with --resume (the checkpoints it reads)")
    if args.overwrite and args.resume:
        parser.error("--resume continues the run of --out, --overwrite replaces it: not both")
    # Resume decisions (a checkpoint skipped, settings changed, nothing to resume) and the
    # run's own lines on stderr.
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("sb3-uav train: %(message)s"))
    training_logger = logging.getLogger("sb3_uav.training")
    level = training_logger.level
    training_logger.addHandler(handler)
    training_logger.setLevel(logging.INFO)
    try:
        # Outputs that cannot be written are said before what a resume would do with them.
        check_output_folders(run)
        plan = ResumePlan.decide(
            run,
            resume=args.resume,
            overwrite=args.overwrite,
            resume_without_buffer=args.resume_without_buffer,
            state=state,
        )
        model = train(
            run,
            progress_bar=not args.no_progress,
            trust_model=args.trust_model,
            on_eval=None if args.quiet else EvaluationPrinter(run.timesteps_per_env_step),
            plan=plan,
        )
    except RunSetupError as error:
        parser.error(str(error))
    except (TrainingDiverged, ImitationDiverged, ResultWriteError, CloneFileError) as error:
        print(f"sb3-uav train: error: {error}", file=sys.stderr)
        return 1
    except TrainingInterrupted as interrupt:
        name = signal.Signals(interrupt.signum).name
        print(f"interrupted ({name}): checkpoint {interrupt.checkpoint}; rerun with --resume")
        return 128 + interrupt.signum
    except KeyboardInterrupt:
        print("interrupted before training started: nothing written")
        return 130
    finally:
        training_logger.removeHandler(handler)
        training_logger.setLevel(level)
    env_steps = model.num_timesteps // run.timesteps_per_env_step
    print(
        f"trained {run.algo} for {env_steps} env steps ({model.num_timesteps} SB3 timesteps): "
        f"{run.model_path}"
    )
    return 0


def _run_of_args(
    args: argparse.Namespace, parser: argparse.ArgumentParser, state: RunState | None = None
) -> TrainingRun:
    """The run the flags ask for. A new run: the flags, RUN_DEFAULTS for those not given. A
    resume: the run recorded in ``NAME.yaml``, changed by the flags given only (the resume
    plan then refuses the changes a resume may not make, listing each).

    :param state: the files of ``--out`` as read (None: read them now).
    """
    from sb3_uav.envs.uav_aoi.message_channel import MessageChannel
    from sb3_uav.learners.registry import load_hyperparams
    from sb3_uav.training.resume import RunState
    from sb3_uav.training.run import TrainingRun

    state = state if state is not None else RunState.read(args.out)
    files = state.files
    if args.resume and not state.holds_a_run():
        parser.error(
            f"--resume: {args.out} holds no run to resume (no {files.config_path.name}, "
            f"{files.model_path.name} or checkpoint in {files.checkpoint_dir}/): check --out "
            "for a typo, or drop --resume to start a new run there"
        )
    given = {key: getattr(args, key) for key in RUN_DEFAULTS if getattr(args, key) is not None}
    recorded = None
    if args.resume and state.record_error is not None:
        raise ValueError(f"--resume: {state.record_error}")
    if args.resume and state.record is not None:
        values = state.record
        if args.device is not None:
            # A resume may move a run to another device: the record's may not exist here.
            values = {**values, "device": args.device}
        try:
            recorded = TrainingRun.from_dict(values, out=args.out)
        except (TypeError, ValueError) as error:
            raise ValueError(f"--resume: {files.config_path} does not read: {error}") from None
    if recorded is None:
        if args.algo is None:
            why = f" ({files.config_path.name} is missing)" if args.resume else ""
            parser.error(f"the following arguments are required: --algo{why}")
        settings = {**RUN_DEFAULTS, **given}
        algo, config, tensorboard_log = args.algo, config_from_args(args, parser), None
        hyperparams: dict[str, Any] = {}
    else:
        channel = recorded.message_channel or MessageChannel()
        settings = {
            **{key: getattr(recorded, key) for key in RUN_DEFAULTS if hasattr(recorded, key)},
            "message_loss": channel.loss,
            "message_delay": channel.delay_slots,
            "message_noise": channel.noise_std,
            **given,
        }
        algo = args.algo or recorded.algo
        config = config_from_args(args, parser, base=recorded.config)
        tensorboard_log = recorded.tensorboard_log
        # Another learner's record: its defaults, so that the refusal lists the learner.
        hyperparams = recorded.hyperparams if algo == recorded.algo else {}
    if args.hyperparams:
        hyperparams = load_hyperparams(args.hyperparams, algo)
    args.message_loss, args.message_delay, args.message_noise = (
        settings[key] for key in ("message_loss", "message_delay", "message_noise")
    )
    return TrainingRun(
        algo=algo,
        config=config,
        env_steps=settings["env_steps"],
        seed=settings["seed"],
        n_envs=settings["n_envs"],
        hyperparams=hyperparams,
        out=args.out,
        tensorboard_log=args.tensorboard_log or tensorboard_log,
        checkpoint_freq=settings["checkpoint_freq"],
        eval_freq=settings["eval_freq"],
        eval_episodes=settings["eval_episodes"],
        eval_seed=settings["eval_seed"],
        device=settings["device"],
        message_channel=message_channel_from_args(args, config),
    )


TRAIN = Subcommand(
    name="train",
    help="train a learner (cadtc, ddpg, ...) with checkpoints and TensorBoard logs",
    add_arguments=_add_train_arguments,
    run=_run_train,
)
"""The ``train`` subcommand (``sb3_uav.cli.commands`` registers it)."""
