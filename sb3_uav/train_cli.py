"""``sb3-uav train``: train a learner with checkpoints, held-out evaluations and TensorBoard
logs. ``TRAIN`` is the subcommand ``sb3_uav.cli`` registers; torch and SB3 load when it runs.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from sb3_uav.cli_args import (
    VALIDATION_EVAL_SEED,
    Subcommand,
    add_budget_arguments,
    add_config_arguments,
    add_message_channel_arguments,
    add_trust_model_argument,
    config_from_args,
    learner_names,
    message_channel_from_args,
    non_negative_int,
    positive_int,
)


def _add_train_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--algo", required=True, choices=learner_names(), help="the learner")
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
        type=Path,
        required=True,
        metavar="models/NAME",
        help="writes NAME.zip, NAME.yaml (resolved config) and NAME_checkpoints/",
    )
    parser.add_argument(
        "--resume",
        action="store_true",
        help="continue from the newest checkpoint of --out that loads, with the settings "
        "recorded in NAME.yaml (only --env-steps, --checkpoint-freq, --eval-freq, "
        "--eval-episodes, --eval-seed, --tensorboard-log and --device may change)",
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
        type=positive_int,
        default=10_000,
        help="env steps between checkpoints (model + replay buffer; default 10000)",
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


def _run_train(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    import logging
    import signal

    import yaml

    from sb3_uav.callbacks import EvaluationPrinter, TrainingDiverged
    from sb3_uav.files import ResultWriteError
    from sb3_uav.imitation import ImitationDiverged
    from sb3_uav.registry import load_hyperparams
    from sb3_uav.run import RunSetupError, TrainingRun
    from sb3_uav.training import TrainingInterrupted, train

    config = config_from_args(args, parser)
    try:
        hyperparams = load_hyperparams(args.hyperparams, args.algo) if args.hyperparams else {}
        run = TrainingRun(
            algo=args.algo,
            config=config,
            env_steps=args.env_steps,
            seed=args.seed,
            n_envs=args.n_envs,
            hyperparams=hyperparams,
            out=args.out,
            tensorboard_log=args.tensorboard_log,
            checkpoint_freq=args.checkpoint_freq,
            eval_freq=args.eval_freq,
            eval_episodes=args.eval_episodes,
            eval_seed=args.eval_seed,
            device=args.device,
            message_channel=message_channel_from_args(args, config),
        )
    except (ValueError, OSError, yaml.YAMLError) as error:
        parser.error(str(error))
    if args.resume_without_buffer and not args.resume:
        parser.error("--resume-without-buffer goes with --resume")
    if args.trust_model and not args.resume:
        parser.error("--trust-model goes with --resume (the checkpoints it reads)")
    if args.overwrite and args.resume:
        parser.error("--resume continues the run of --out, --overwrite replaces it: not both")
    # Resume decisions (a checkpoint skipped, settings changed, nothing to resume) on stderr.
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("sb3-uav train: %(message)s"))
    training_logger = logging.getLogger("sb3_uav.training")
    level = training_logger.level
    training_logger.addHandler(handler)
    training_logger.setLevel(logging.INFO)
    try:
        model = train(
            run,
            resume=args.resume,
            progress_bar=not args.no_progress,
            resume_without_buffer=args.resume_without_buffer,
            overwrite=args.overwrite,
            trust_model=args.trust_model,
            on_eval=None if args.quiet else EvaluationPrinter(run.timesteps_per_env_step),
        )
    except RunSetupError as error:
        parser.error(str(error))
    except (TrainingDiverged, ImitationDiverged, ResultWriteError) as error:
        print(f"sb3-uav train: error: {error}", file=sys.stderr)
        return 1
    except TrainingInterrupted as interrupt:
        name = signal.Signals(interrupt.signum).name
        if interrupt.checkpoint is None:
            print(f"interrupted ({name}): no checkpoint written (checkpoints are off)")
        else:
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


TRAIN = Subcommand(
    name="train",
    help="train a learner (cadtc, ddpg, ...) with checkpoints and TensorBoard logs",
    add_arguments=_add_train_arguments,
    run=_run_train,
)
"""The ``train`` subcommand (``sb3_uav.cli`` registers it)."""
