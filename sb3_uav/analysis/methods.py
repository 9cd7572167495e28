"""What gets evaluated: a model path or a heuristic name, resolved once into a :class:`Method`.

``sb3-uav evaluate``, the benchmark (its runs and its check before them), ``sb3-uav transfer``,
``sb3-uav compare`` and ``perf/message_channel.py`` all resolve what they evaluate here. A
model is read once (``sb3_uav.learners.model_files.load_recorded_model``): its learner from
the zip, its run record (``NAME.yaml``) at most once, checked against the zip, which gives
its training scenario and message channel, then the zip as data.
A heuristic is built by name for a scenario (``make_heuristic``). The policy is then checked
against the scenario it is evaluated on once (:meth:`Method.check`), and that check is handed
to ``evaluate_on_heldout`` (``model_check``) rather than made again.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sb3_uav.baselines.heuristics import HEURISTICS, make_heuristic
from sb3_uav.envs.config import UAVAoIConfig
from sb3_uav.envs.uav_aoi.message_channel import MessageChannel
from sb3_uav.evaluation import ModelCheck, check_model, sees_state

__all__ = ["Method", "resolve", "resolve_heuristic", "resolve_model"]


@dataclass(frozen=True)
class Method:
    """A trained model or a heuristic, as evaluation needs it.

    :param label: its name in tables and notes: a model's file stem (``NAME`` of
        ``NAME.zip``) or a heuristic's name, unless the caller gave another.
    :param kind: ``"model"``, ``"heuristic"`` or ``"oracle"`` (a heuristic that sees the
        whole state, ``sb3_uav.evaluation.SeesState``).
    :param algo: the learner's name (a model) or the heuristic's.
    :param policy: the loaded model, or the heuristic built for ``config``.
    :param trained_config: a model's training scenario from its run record (None: a
        heuristic, or a model saved from Python without one).
    :param message_channel: the message channel a model was trained with (None: every
        message arrived, or nothing is recorded).
    :param path: the model file (None for a heuristic).
    :param config: the scenario a heuristic was built for (None for a model).
    """

    label: str
    kind: str
    algo: str
    policy: Any
    trained_config: UAVAoIConfig | None = None
    message_channel: MessageChannel | None = None
    path: Path | None = None
    config: UAVAoIConfig | None = None

    @property
    def is_model(self) -> bool:
        """Whether this is a trained model (not a heuristic)."""
        return self.kind == "model"

    @property
    def model(self) -> Any:
        """The loaded model, None for a heuristic."""
        return self.policy if self.is_model else None

    @property
    def scenario(self) -> UAVAoIConfig | None:
        """Where it is evaluated unless told otherwise: a model's training scenario (None if
        not recorded), a heuristic's own."""
        return self.trained_config if self.is_model else self.config

    def policy_for(self, config: UAVAoIConfig, seed: int | None = None) -> Any:
        """The policy in scenario ``config``: the model, or the heuristic built for it.

        :param config: the scenario evaluated.
        :param seed: the seed of a stochastic heuristic (``random``), e.g. the evaluation's.
        """
        if self.is_model:
            return self.policy
        if config == self.config and seed is None:
            return self.policy
        return make_heuristic(self.algo, config, seed=seed)

    def check(self, config: UAVAoIConfig) -> ModelCheck:
        """How the policy reads ``config`` (``sb3_uav.evaluation.check_model``, against the
        training scenario too when recorded): ValueError if it cannot.

        :param config: the scenario evaluated.
        """
        return check_model(self.policy_for(config), config, self.trained_config)


def resolve(
    spec: str | Path,
    config: UAVAoIConfig | None = None,
    seed: int | None = None,
    device: str = "cpu",
    trust_model: bool = False,
    label: str | None = None,
) -> Method:
    """A heuristic's name (``sb3_uav.baselines.heuristics.HEURISTICS``) or a model file.

    :param spec: the heuristic's name, or the model's path (``.zip`` may be left out).
    :param config: a heuristic's scenario (None: the defaults); unused for a model.
    :param seed: a stochastic heuristic's seed; unused for a model.
    :param device: a model's torch device.
    :param trust_model: load a model the SB3 way (``--trust-model``).
    :param label: its name in tables (default: the heuristic's name, the model's file stem).
    """
    if isinstance(spec, str) and spec in HEURISTICS:
        return resolve_heuristic(spec, config, seed, label)
    return resolve_model(spec, device, trust_model, label)


def resolve_heuristic(
    name: str,
    config: UAVAoIConfig | None = None,
    seed: int | None = None,
    label: str | None = None,
) -> Method:
    """The heuristic ``name`` built for ``config``.

    :param name: one of ``HEURISTICS``; ValueError otherwise.
    :param config: its scenario (None: the defaults).
    :param seed: the seed of a stochastic heuristic (``random``).
    :param label: its name in tables (default: ``name``).
    """
    config = config if config is not None else UAVAoIConfig()
    policy = make_heuristic(name, config, seed=seed)
    kind = "oracle" if sees_state(policy) else "heuristic"
    return Method(label or name, kind, name, policy, config=config)


def resolve_model(
    path: str | Path, device: str = "cpu", trust_model: bool = False, label: str | None = None
) -> Method:
    """The model at ``path`` with its learner, training scenario and message channel.

    The learner comes from the zip; a run record beside it (``NAME.yaml``,
    ``sb3_uav.learners.model_files.run_config_path``) is read once and must label the
    zip's learner; the zip is loaded as data (``load_recorded_model``, which hands back the
    record it read).

    :param path: the model file (``.zip`` may be left out).
    :param device: torch device.
    :param trust_model: load the zip the SB3 way, unpickling its data: this runs code from
        the file (``--trust-model``).
    :param label: its name in tables (default: the file stem).
    :raises FileNotFoundError: no model file there.
    :raises ValueError: a zip, record or message channel that is not valid or does not
        belong together (``UntrustedModelError`` for a zip that would run code).
    """
    from sb3_uav.learners.model_files import load_recorded_model

    path = Path(path)
    model, learner, record = load_recorded_model(path, device, trust_model)
    trained = channel = None
    if record is not None:
        trained = UAVAoIConfig.from_dict(record["scenario"])
        recorded = record.get("message_channel")
        try:
            channel = None if recorded is None else MessageChannel.from_dict(recorded)
        except ValueError as error:
            raise ValueError(f"the message_channel of its run record: {error}") from None
    name = label or path.name.removesuffix(".zip")
    return Method(name, "model", learner.name, model, trained, channel, path)
