"""Which observation view a policy reads, and its input: one definition, the learner's own.

:func:`check_model` finds, from a policy's observation space, which slot view of
``sb3_uav.vec_env.views`` it reads (the local, joint or centralized view, with or without the
global state) and whether it fits a scenario; :meth:`ModelCheck.slot_view` builds that view
as its training VecEnv does (``sb3_uav.vec_env.make_view``), so evaluation gives a model
exactly the observations it was trained on. A heuristic (no observation space) reads the
local view; an oracle (:class:`SeesState`) reads the core's whole state instead.

``sb3_uav.vec_env`` (Stable-Baselines3) is imported on first use: importing this module, or
``sb3_uav.evaluation``, stays light.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from sb3_uav.envs.batch import UAVAoIBatch
from sb3_uav.envs.config import UAVAoIConfig
from sb3_uav.envs.observation import ObservationLayout
from sb3_uav.envs.uav_aoi.joint_observation import JointObservationLayout
from sb3_uav.envs.uav_aoi.message_channel import MessageChannel

if TYPE_CHECKING:
    from sb3_uav.vec_env import SlotView


class PredictsActions(Protocol):
    """Anything with Stable-Baselines3's ``predict``: a heuristic or a trained model."""

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]: ...


class SeesState(Protocol):
    """An oracle that acts on the whole state of the core, not on observations.

    Such a policy is not deployable (no UAV sees the whole state): it is a reference, as the
    full-information planner. ``evaluate_on_heldout`` recognises it by ``sees_state = True`` and
    calls ``act_on_state(core)`` each slot instead of ``predict``; it must not change the core.
    """

    sees_state: bool
    note: str
    """How outputs label its results (an oracle, or what it reads of the state)."""

    def act_on_state(self, core: UAVAoIBatch) -> np.ndarray:
        """Normalised velocities ``(B, N, 2)`` for the core's current state."""
        ...

    def estimated_seconds(self, n_episodes: int, max_batch: int) -> float:
        """Estimated CPU seconds of ``n_episodes`` episodes, ``max_batch`` stepped together."""
        ...


def sees_state(policy: Any) -> bool:
    """Whether ``policy`` is an oracle acting on the core's state (``sees_state = True``).

    :param policy: a policy given to ``evaluate_on_heldout``.
    """
    return getattr(policy, "sees_state", False) is True


@dataclass(frozen=True)
class ModelCheck:
    """How a policy reads a scenario (:func:`check_model`).

    :param view: the name of the slot view it reads, ``"local"``, ``"joint"`` or
        ``"centralized"`` (``sb3_uav.vec_env.VIEWS``), or ``"state"`` for an oracle
        (``SeesState``).
    :param config: the scenario checked.
    :param notes: notices for the reader, e.g. that this is a transfer evaluation (another
        team size or sensor count than the model was trained on).
    :param with_state: its observations end with the global state (a critic that sees the
        state, ``critic_observation="state"``), as its view's do.
    """

    view: str
    config: UAVAoIConfig
    notes: tuple[str, ...] = ()
    with_state: bool = False

    def slot_view(
        self, message_channel: MessageChannel | None = None, seed: int | None = None
    ) -> SlotView | None:
        """The view the policy reads, built as for its training VecEnv
        (``sb3_uav.vec_env.make_view``); None for an oracle.

        :param message_channel: lost, late or noisy neighbour messages on the joint view.
        :param seed: seed of the channel's drops and noise (the evaluation's env seed).
        :raises ValueError: a channel that is not perfect for a policy of another view.
        """
        if self.view == "state":
            return None
        from sb3_uav.vec_env import VIEWS, make_view

        if message_channel is not None and message_channel.is_perfect:
            message_channel = None
        if message_channel is not None and self.view != "joint":
            raise ValueError(
                f"a message channel applies to policies that read the joint view (CADTC, "
                f"CADTC-noSC, auction-joint); this one reads the {self.view} view and receives "
                "no messages: evaluate it without message_channel"
            )
        reader = _Reader(VIEWS[self.view])
        view = make_view(reader, self.config, message_channel, self.with_state)
        if seed is not None:
            view.seed(seed)
        return view

    @property
    def observation_fn(self) -> Callable[[UAVAoIBatch], np.ndarray] | None:
        """``observation_fn(core) -> (B, N, d')``, the policy's input from a core's state
        (:meth:`slot_view`'s ``core_observations``); None where that is the core's local
        observations as they are, or for an oracle."""
        view = self.slot_view()
        return None if view is None or view.reads_local else view.core_observations


@dataclass(frozen=True)
class _Reader:
    """A reader of ``view`` for ``sb3_uav.vec_env.make_view`` (what it needs of a learner)."""

    view: type[SlotView]
    name: str = "the policy"
    actions: str = "velocity"


def observation_shapes(config: UAVAoIConfig) -> dict[str, tuple[int, ...]]:
    """The observation shape of each slot view (``sb3_uav.vec_env.VIEWS``) in scenario
    ``config``, without the global state.

    :param config: the scenario.
    """
    from sb3_uav.vec_env import VIEWS

    return {name: tuple(view(config).observation_space.shape) for name, view in VIEWS.items()}


def check_model(
    policy: Any, config: UAVAoIConfig, trained_config: UAVAoIConfig | None = None
) -> ModelCheck:
    """Which view ``policy`` reads, from its observation space, and whether it fits ``config``.

    A model with a 2-D observation space ``(N', d)`` reads the centralized view; a 1-D one
    ``(s,)`` reads the local view when ``s`` is the scenario's local size and the joint view
    when it is the joint size (a CADTC policy must be joint). A policy without an observation
    space (a heuristic) reads the local observations; an oracle (``sees_state``) the state.
    A per-agent policy serves any team size and sensor count whose observation size it reads:
    when that differs from the training scenario's (``trained_config``, or ``N'`` for the
    centralized view) the result carries a transfer-evaluation notice.

    Raises ValueError, saying which counts differ, when the observation sizes do not match
    (``config``'s, or ``trained_config``'s: then the model is not the one it records).

    :param policy: a trained SB3 model or policy, a heuristic, or an oracle.
    :param config: the scenario to evaluate on.
    :param trained_config: the scenario the model was trained on, if known.
    """
    if sees_state(policy):
        return ModelCheck("state", config)
    shape = getattr(getattr(policy, "observation_space", None), "shape", None)
    if shape is None:
        return ModelCheck("local", config)
    shape = tuple(int(size) for size in shape)
    state_size = _state_size(policy)
    if state_size:
        # The actor slices the trailing global state off (sb3_uav.global_state), so it reads
        # the view before it.
        shape = (shape[0] - state_size,)
    cadtc = _is_cadtc(policy)
    if trained_config is not None and _view_of(shape, trained_config, cadtc) is None:
        raise ValueError(_shape_mismatch(shape, trained_config, trained_config, cadtc))
    view = _view_of(shape, config, cadtc)
    if view is None:
        raise ValueError(_shape_mismatch(shape, config, trained_config, cadtc))
    trained = _trained_counts(shape, view, trained_config)
    notes: tuple[str, ...] = ()
    if trained is not None and trained != (config.num_uavs, config.num_sensors):
        notes = (
            f"transfer evaluation: the model was trained with N={trained[0]} UAVs"
            + (f", K={trained[1]} sensors" if trained[1] is not None else "")
            + f" and is evaluated with N={config.num_uavs}, K={config.num_sensors} (the same "
            f"observation size, so its policy can act, on a team or sensor count it did not "
            "train on)",
        )
    return ModelCheck(view, config, notes, with_state=state_size > 0)


def _view_of(shape: tuple[int, ...], config: UAVAoIConfig, cadtc: bool) -> str | None:
    """The view whose observations have ``shape`` in ``config`` (None: none; a CADTC policy
    reads the joint view only)."""
    shapes = observation_shapes(config)
    if len(shape) == 2:
        view = "centralized" if shape[1] == shapes["local"][0] else None
    else:
        view = next((name for name in ("local", "joint") if shapes[name] == shape), None)
    if cadtc and view == "local" and shapes["joint"] == shape:
        view = "joint"
    return None if cadtc and view != "joint" else view


def _state_size(policy: Any) -> int:
    """The length of the global state that ends each of ``policy``'s observations (a critic
    that sees the state, ``critic_observation="state"``), 0 for every other policy."""
    return int(getattr(getattr(policy, "policy", policy), "state_size", 0))


def _is_cadtc(policy: Any) -> bool:
    # Looked up, not imported: a CADTC model exists only once its module (and torch) is loaded.
    module = sys.modules.get("sb3_uav.cadtc.policies")
    if module is None:
        return False
    return isinstance(getattr(policy, "policy", policy), module.CADTCPolicy)


def _trained_counts(
    shape: tuple[int, ...], view: str, trained_config: UAVAoIConfig | None
) -> tuple[int, int | None] | None:
    """``(N, K)`` of the training scenario, as far as it is known (K: None if unknown)."""
    if trained_config is not None:
        return trained_config.num_uavs, trained_config.num_sensors
    if view == "centralized":
        return shape[0], None
    return None


def _shape_mismatch(
    shape: tuple[int, ...],
    config: UAVAoIConfig,
    trained_config: UAVAoIConfig | None,
    cadtc: bool,
) -> str:
    shapes = observation_shapes(config)
    if len(shape) == 2:
        expected = f"centralized {shapes['centralized']}"
    elif cadtc:
        expected = f"joint {shapes['joint']} (a CADTC policy reads the joint view)"
    else:
        expected = f"local {shapes['local']} or joint {shapes['joint']}"
    message = (
        f"the model reads observations of shape {shape} but the scenario (observed_sensors="
        f"{config.observed_sensors}, observed_uavs={config.observed_uavs}) gives {expected}"
    )
    if trained_config is not None:
        changed = [
            f"{name}={getattr(trained_config, name)} (here {getattr(config, name)})"
            for name in ("observed_sensors", "observed_uavs")
            if getattr(trained_config, name) != getattr(config, name)
        ]
        if changed:
            return f"{message}; it was trained with {', '.join(changed)}: evaluate it with those"
        return (
            f"{message}; its recorded training scenario gives the same: the zip does not match it"
        )
    fitting = _fitting_counts(shape, config.observed_uavs)
    if fitting:
        return f"{message}; its size fits {fitting}: set those (--set FIELD=VALUE)"
    return message


def _fitting_counts(shape: tuple[int, ...], observed_uavs: int) -> str | None:
    """The observed_sensors that gives an observation of ``shape`` with ``observed_uavs``."""
    size = shape[-1]
    views = [("centralized" if len(shape) == 2 else "local", size)]
    if len(shape) == 1:
        try:
            joint = JointObservationLayout.from_observation_size(size, observed_uavs)
        except ValueError:
            pass
        else:
            views.append(("joint", joint.local_size))
    for view, local in views:
        try:
            layout = ObservationLayout.from_size(local, observed_uavs)
        except ValueError:
            continue
        return (
            f"observed_sensors={layout.observed_sensors} with observed_uavs={observed_uavs} "
            f"({view} view)"
        )
    return None
