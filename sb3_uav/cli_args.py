"""Argument helpers shared by the ``sb3-uav`` subcommands, with no heavy imports.

``sb3_uav.cli.commands`` builds its parser from this module, ``sb3_uav.envs.config`` and
``argparse``
only, so ``sb3-uav --help`` and every ``sb3-uav COMMAND --help`` start without torch,
Stable-Baselines3, matplotlib or Optuna; a subcommand imports those when it runs. The
subcommand modules (``sb3_uav.cli.commands``, ``sb3_uav.tuning.cli``, ``sb3_uav.benchmark``) import
from here and never from each other, so there is no import cycle between them.
"""

from __future__ import annotations

import argparse
import dataclasses
import difflib
import math
import sys
import typing
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sb3_uav.envs.config import UAVAoIConfig, check_core_memory, field_names
from sb3_uav.envs.uav_aoi.message_channel import MessageChannel

BUILTIN_LEARNERS = (
    "cadtc",
    "cadtc-nosc",
    "ddpg",
    "td3",
    "tqc",
    "maddpg",
    "matd3",
    "ippo",
    "mappo",
    "ippo-targets",
    "mappo-targets",
    "cadtc-ppo-targets",
)
"""The learners ``sb3_uav.learners.registry`` registers (``LEARNERS``), named here without
importing it (it imports torch); tests/test_packaging.py checks the two agree."""

VALIDATION_EVAL_SEED = 1
"""The evaluation seed that chooses models: ``train``'s held-out evaluations (which pick
``NAME_best.zip``), ``tune``'s trials and the benchmark's learning curves default to it, the
validation layouts (``EVAL_SEED_OFFSET + 1``). The results are scored on the test layouts of
seed 0 (``evaluate --seed 0``, the benchmark's final evaluation), which no choice has seen."""


@dataclass(frozen=True)
class Subcommand:
    """One ``sb3-uav`` subcommand.

    :param name: the word on the command line.
    :param help: one-line description for ``sb3-uav --help``.
    :param add_arguments: adds the subcommand's arguments to its parser; imports nothing
        heavy, it runs for every ``sb3-uav`` call.
    :param run: runs it with the parsed arguments and its parser (for ``parser.error``);
        returns the exit code. It imports the modules it needs.
    """

    name: str
    help: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace, argparse.ArgumentParser], int]


class UsageParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose "required" errors name a mistyped option first.

    argparse checks required arguments before it reports unknown ones, so ``evaluate --polcy
    greedy`` would answer "one of the arguments --policy --model is required" and hide the
    typo. Here such an error becomes the unknown options with their closest matches
    (:func:`unrecognized_message`) whenever the command line holds an option this parser does
    not know. Sub-parsers are of the same class (argparse's default ``parser_class``).
    """

    _argv: list[str] | None = None

    def parse_known_args(self, args=None, namespace=None):
        self._argv = list(sys.argv[1:] if args is None else args)
        return super().parse_known_args(args, namespace)

    def error(self, message: str) -> typing.NoReturn:
        required = message.startswith(("the following arguments are required", "one of the "))
        unknown = [argument for argument in self._argv or [] if self._is_unknown(argument)]
        if required and unknown:
            message = unrecognized_message(self, unknown)
        super().error(message)

    def _is_unknown(self, argument: str) -> bool:
        if not argument.startswith("--") or argument == "--":
            return False
        name = argument.split("=", 1)[0]
        # An unambiguous prefix is an abbreviation argparse accepts.
        return not any(option.startswith(name) for option in self._option_string_actions)


def unrecognized_message(parser: argparse.ArgumentParser, unknown: list[str]) -> str:
    """``unrecognized arguments: ...`` for ``parser``, each unknown option with the closest of
    the parser's options ("did you mean --n-envs?": underscores and case count little).

    :param parser: the subcommand's parser.
    :param unknown: the arguments it did not recognise.
    """
    options = [option for action in parser._actions for option in action.option_strings]
    normalised = {option.replace("_", "-").lower(): option for option in options}
    hints = []
    for argument in unknown:
        if not argument.startswith("--"):
            continue
        name = argument.split("=", 1)[0]
        close = difflib.get_close_matches(name.replace("_", "-").lower(), normalised, n=1)
        if close:
            hints.append(f"{name}: did you mean {normalised[close[0]]}?")
    message = f"unrecognized arguments: {' '.join(unknown)}"
    return message + ("" if not hints else " (" + "; ".join(hints) + ")")


def learner_name(text: str) -> str:
    """``type=`` of ``--algo``: a learner name in any case, ``_`` for ``-`` (``CADTC``,
    ``cadtc_nosc``); argparse then checks it against the choices."""
    return text.strip().lower().replace("_", "-")


def learner_names() -> list[str]:
    """The ``--algo`` choices, sorted: the registered learners
    (``sb3_uav.learners.registry.LEARNERS``)
    once that module is loaded, so learners added to ``LEARNERS`` are offered; before, the
    built-in ones (``BUILTIN_LEARNERS``), without importing torch.
    """
    learners = getattr(sys.modules.get("sb3_uav.learners.registry"), "LEARNERS", None)
    return sorted(BUILTIN_LEARNERS if learners is None else learners)


SCENARIO_NAMES = "paper, authors-code"
"""The built-in scenarios (``sb3_uav.scenarios``), named in ``--config``'s help without
listing the package's files for every ``sb3-uav`` call; tests/test_scenarios.py checks them."""


def add_trust_model_argument(parser: argparse.ArgumentParser, what: str) -> None:
    """``--trust-model``: load ``what`` (model zips) the SB3 way, unpickling their data.

    :param parser: the subcommand's parser.
    :param what: the files it applies to, e.g. ``"--model"``.
    """
    parser.add_argument(
        "--trust-model",
        action="store_true",
        help=f"load {what} the Stable-Baselines3 way, unpickling its data: this runs code from "
        "the file, so only for files you trust (default: read as data, what SB3 pickles is "
        "rebuilt from NAME.yaml and the zip's text, and a zip holding anything else is refused)",
    )


def add_config_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the scenario arguments shared by every subcommand that builds an env.

    :param parser: the subcommand's parser.
    """
    group = parser.add_argument_group("scenario")
    group.add_argument(
        "--config",
        metavar="NAME|FILE.yaml",
        help=f"a built-in scenario ({SCENARIO_NAMES}; docs/environment.md) or a YAML "
        "mapping of UAVAoIConfig fields",
    )
    group.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="override one config field, after --config (repeatable), e.g. --set num_uavs=3",
    )
    group.add_argument(
        "--aoi-weight",
        type=float,
        metavar="LAMBDA",
        help="the reward's AoI weight lambda in [0, 1] (applied last)",
    )


def config_from_args(
    args: argparse.Namespace,
    parser: argparse.ArgumentParser,
    base: UAVAoIConfig | None = None,
) -> UAVAoIConfig:
    """The scenario: ``base`` (default: the defaults), then ``--config``, then each ``--set``,
    then ``--aoi-weight``.

    Any problem (missing file, non-mapping YAML, unknown field, bad value) ends through
    ``parser.error`` (exit code 2) with the reason.

    :param args: parsed arguments of a parser given ``add_config_arguments``.
    :param parser: that parser.
    :param base: the configuration the arguments change.
    """
    values: dict[str, Any] = {} if base is None else base.to_dict()
    if args.config is not None:
        from sb3_uav.scenarios import scenario_values

        try:
            values.update(scenario_values(args.config, "--config"))
        except ValueError as error:
            parser.error(str(error))
    for item in args.overrides:
        name, value = _parse_override(item, parser)
        values[name] = value
    if args.aoi_weight is not None:
        values["aoi_weight"] = args.aoi_weight
    try:
        config = UAVAoIConfig.from_dict(values)
        check_core_memory(config, 1)  # more copies at once: refused where they are built
    except ValueError as error:
        parser.error(str(error))
    return config


def add_message_channel_arguments(parser: argparse.ArgumentParser, use: str) -> None:
    """Add ``--message-loss``, ``--message-delay`` and ``--message-noise``: the message
    channel (``sb3_uav.envs.uav_aoi.message_channel.MessageChannel``) of the joint view.

    :param parser: the subcommand's parser.
    :param use: what the channel does in this subcommand, ending the group's description.
    """
    group = parser.add_argument_group(
        "message channel",
        "lost, late or noisy neighbour messages on the joint observation; only models that "
        "read it (cadtc, cadtc-nosc, the auction-joint heuristic) exchange messages, a "
        f"local-view model (ddpg, td3) or maddpg/matd3 has none. {use}",
    )
    group.add_argument(
        "--message-loss",
        type=probability,
        default=0.0,
        metavar="P",
        help="each neighbour message is dropped with probability P in [0, 1] (its block "
        "zeroed, its mask 0) (default 0)",
    )
    group.add_argument(
        "--message-delay",
        type=non_negative_int,
        default=0,
        metavar="SLOTS",
        help="messages carry the neighbour's observation from SLOTS slots earlier, integer "
        ">= 0 (the reset's in an episode's first SLOTS slots) (default 0)",
    )
    group.add_argument(
        "--message-noise",
        type=non_negative_float,
        default=0.0,
        metavar="STD",
        help="Gaussian noise of std STD >= 0 on each message entry, clipped to the "
        "observation bounds (default 0)",
    )


def message_channel_from_args(
    args: argparse.Namespace, config: UAVAoIConfig
) -> MessageChannel | None:
    """The channel of :func:`add_message_channel_arguments`; None when every message arrives.

    :param args: parsed arguments of a parser given :func:`add_message_channel_arguments`.
    :param config: the scenario the channel carries messages in.
    :raises ValueError: a channel where no message can be exchanged (one UAV, or no observed
        neighbour) or a delay of a whole episode or more (no message would ever arrive).
    """
    channel = MessageChannel(args.message_loss, args.message_delay, args.message_noise)
    if channel.is_perfect:
        return None
    if config.num_uavs == 1 or config.observed_uavs == 0:
        raise ValueError(
            "--message-loss/--message-delay/--message-noise: this scenario exchanges no "
            f"message (num_uavs={config.num_uavs}, observed_uavs={config.observed_uavs})"
        )
    if channel.delay_slots >= config.episode_length:
        raise ValueError(
            f"--message-delay {channel.delay_slots} is an episode or more (episode_length "
            f"{config.episode_length}): no message would arrive"
        )
    return channel


def _parse_override(item: str, parser: argparse.ArgumentParser) -> tuple[str, Any]:
    """``parse_override`` for a parser: a bad item ends through ``parser.error``."""
    try:
        return parse_override(item)
    except ValueError as error:
        parser.error(str(error))


def parse_override(item: str, flag: str = "--set") -> tuple[str, Any]:
    """``"field=value"`` -> ``(field, value converted to the field's type)``: the parser of
    ``--set`` (``sb3-uav compare`` reads its bracketed scenario changes with it too).

    :param item: the ``FIELD=VALUE`` text.
    :param flag: what the messages name, e.g. ``"--set"``.
    :raises ValueError: no ``=``, an unknown field (with the closest names) or a value of the
        wrong type.
    """
    name, sep, text = item.partition("=")
    name, text = name.strip(), text.strip()
    if not sep or not name:
        raise ValueError(f"{flag} expects FIELD=VALUE, got {item!r}")
    types = _config_field_types()
    if name not in types:
        close = difflib.get_close_matches(name, list(types), n=3)
        hint = f"did you mean {', '.join(close)}? " if close else ""
        raise ValueError(
            f"{flag}: unknown UAVAoIConfig field {name!r}; {hint}valid fields: {field_names()}"
        )
    field_type = types[name]
    try:
        return name, field_type(text)
    except ValueError:
        raise ValueError(f"{flag} {name}: {text!r} is not a valid {field_type.__name__}") from None


def _config_field_types() -> dict[str, type]:
    # The annotations are strings (postponed evaluation); get_type_hints resolves them.
    hints = typing.get_type_hints(UAVAoIConfig)
    return {field.name: hints[field.name] for field in dataclasses.fields(UAVAoIConfig)}


def add_budget_arguments(
    parser: argparse.ArgumentParser | argparse._ArgumentGroup, default_env_steps: int, per: str
) -> None:
    """Add ``--env-steps``, a training budget counted in env steps for every learner (SB3's
    timesteps stay inside SB3: their meaning varies by learner).

    :param parser: the subcommand's parser or one of its argument groups.
    :param default_env_steps: the budget without either flag.
    :param per: what the budget is of, e.g. ``"per training run"``.
    """
    parser.add_argument(
        "--env-steps",
        type=positive_int,
        default=default_env_steps,
        metavar="STEPS",
        help=f"training budget {per} in env steps (one env step moves all N UAVs of a "
        "scenario copy once), the same for every learner: SB3 counts N timesteps per env step "
        f"for the per-agent learners, 1 for maddpg/matd3 (default {default_env_steps})",
    )


DEFAULT_TORCH_THREADS = 1
"""torch CPU threads per process unless ``--torch-threads`` says otherwise: one, so runs side
by side (benchmark workers, tune workers, a shared machine) do not oversubscribe its cores;
small networks train fastest on one thread anyway."""


def add_torch_threads_argument(
    parser: argparse.ArgumentParser | argparse._ArgumentGroup, what: str
) -> None:
    """Add ``--torch-threads`` (every subcommand that runs torch): set with
    :func:`set_torch_threads` before the work starts.

    :param parser: the subcommand's parser or one of its argument groups.
    :param what: whose threads, e.g. ``"each trial's training"``.
    """
    parser.add_argument(
        "--torch-threads",
        type=positive_int,
        default=DEFAULT_TORCH_THREADS,
        metavar="N",
        help=f"torch CPU threads of {what} (default {DEFAULT_TORCH_THREADS}: one per process, "
        "which does not oversubscribe a shared machine and is fastest for small networks)",
    )


def set_torch_threads(threads: int) -> None:
    """Use ``threads`` torch CPU threads in this process (``--torch-threads``; imports torch).

    :param threads: the thread count, >= 1.
    """
    import torch

    torch.set_num_threads(threads)


def timesteps_per_env_step(algo: str, config: UAVAoIConfig) -> int:
    """The learner's SB3 timesteps per env step (``sb3_uav.training.trainer.slots_per_env``, the one
    conversion of the console's env steps, the benchmark's too): every ``--env-steps``,
    ``--eval-freq``, ``--checkpoint-freq`` and ``--pruner-warmup-steps`` is multiplied by it.
    Imports the learners (torch): call it when running.

    :param algo: the learner's name.
    :param config: the scenario (its ``num_uavs``).
    """
    from sb3_uav.learners.registry import get_learner, slots_per_env

    return slots_per_env(get_learner(algo), config)


def check_device(device: Any) -> str:
    """``device`` as a torch device this machine has, for a run to record what ran: ``"auto"``
    becomes ``"cuda"`` or ``"cpu"`` (SB3's choice); a CUDA or MPS device without one is refused
    (SB3 would fall back to the CPU in silence). Imports torch.

    :param device: the ``--device`` argument.
    :raises ValueError: not a torch device, or one this machine does not have.
    """
    import torch

    if device == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    try:
        parsed = torch.device(device)
    except (RuntimeError, TypeError, ValueError):
        raise ValueError(
            f"device {device!r} is not a torch device: e.g. cpu, cuda, cuda:1, mps or auto"
        ) from None
    if parsed.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(
            f"device {device!r}: this machine has no CUDA device (torch.cuda.is_available() is "
            "False): use --device cpu"
        )
    if parsed.type == "mps" and not torch.backends.mps.is_available():
        raise ValueError(f"device {device!r}: this machine has no MPS device: use --device cpu")
    return str(device)


def positive_int(text: str) -> int:
    """``type=`` of an integer argument >= 1 (argparse reports anything else)."""
    value = int_argument(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {value}")
    return value


def non_negative_int(text: str) -> int:
    """``type=`` of an integer argument >= 0 (argparse reports anything else)."""
    value = int_argument(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be an integer >= 0, got {value}")
    return value


def probability(text: str) -> float:
    """``type=`` of a probability argument in [0, 1] (argparse reports anything else)."""
    value = non_negative_float(text)
    if value > 1.0:
        raise argparse.ArgumentTypeError(f"must be a probability in [0, 1], got {value:g}")
    return value


def non_negative_float(text: str) -> float:
    """``type=`` of a finite real argument >= 0 (argparse reports anything else)."""
    value = _float(text)
    if not 0.0 <= value < math.inf:
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0, got {text}")
    return value


def positive_float(text: str) -> float:
    """``type=`` of a finite real argument > 0 (argparse reports anything else)."""
    value = _float(text)
    if not 0.0 < value < math.inf:
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return value


def _float(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None


def int_argument(text: str) -> int:
    """``type=`` of an integer argument (argparse reports a non-integer)."""
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None


def non_empty_text(text: str) -> str:
    """``type=`` of a name or URL argument (``--storage``, ``--study-name``): an empty or blank
    one would read as "not given" and change what runs without a word, so argparse refuses
    it."""
    if not text.strip():
        raise argparse.ArgumentTypeError(f"must not be empty, got {text!r}: leave the flag out")
    return text


def model_file_problem(path: str | Path) -> str | None:
    """Why ``path`` is no saved SB3 model, or None (also when it does not exist: the loader
    then says where it looked).

    Read before loading, so that a folder or another zip is one line, not a traceback from
    deep inside SB3: a folder, a file that is not a zip, or a zip without SB3's ``data`` and
    ``policy.pth`` entries. ``NAME`` stands for ``NAME.zip`` when only the latter exists, as
    the loader reads it. The reason does not repeat the path: the caller names it.

    :param path: the ``--model`` argument.
    """
    path = Path(path)
    zipped = path.with_name(f"{path.name}.zip")
    if not path.exists() and path.suffix != ".zip" and zipped.exists():
        path = zipped
    if path.is_dir():
        return "it is a folder, not a saved model: name the NAME.zip that `sb3-uav train` wrote"
    if not path.exists():
        return None
    try:
        with zipfile.ZipFile(path) as archive:
            names = set(archive.namelist())
    except (zipfile.BadZipFile, OSError) as error:
        return f"not a zip file ({error}), so not a saved model"
    lacking = [name for name in ("data", "policy.pth") if name not in names]
    if lacking:
        return (
            f"the zip has no {' and no '.join(lacking)}, so it is not a saved "
            "Stable-Baselines3 model"
        )
    return None
