"""Exploration noise with a schedule: the CADTC authors' linearly decaying noise scale.

The authors' code multiplies its exploration noise by a scale that falls linearly from 1 to 0
over the first 20,000 of 50,000 episodes, then explores no more. SB3's action noises have a
fixed scale; :class:`ScheduledActionNoise` wraps any of them with such a schedule and is an
ordinary SB3 ``ActionNoise``: pass it as ``action_noise=`` to TD3/DDPG/MADDPG. It is saved and
loaded with the model (SB3 pickles ``action_noise``), so a resumed run continues the schedule
where it stopped. :class:`ActionNoiseSpec` is the typed form of the hyperparameters'
``action_noise`` section, parsed once, that builds the noise for a learner's action shape.
:class:`BatchedActionNoise` draws SB3's per-slot copies of a Gaussian noise in one call, with
the same numbers (``sb3_uav.learners.fast_updates`` uses it in collection).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Any

import numpy as np
from stable_baselines3.common.noise import (
    ActionNoise,
    NormalActionNoise,
    OrnsteinUhlenbeckActionNoise,
    VectorizedActionNoise,
)

from sb3_uav.envs.validation import check_positive_int

__all__ = ["NOISES", "NOISE_KEYS", "ActionNoiseSpec", "BatchedActionNoise", "ScheduledActionNoise"]

NOISES = {"normal": NormalActionNoise, "ornstein_uhlenbeck": OrnsteinUhlenbeckActionNoise}
"""The ``action_noise.type`` values and the SB3 noise each names."""

NOISE_KEYS = {"type", "sigma", "decay_episodes", "initial_scale", "final_scale"}
"""The keys of an ``action_noise`` section (the fields of :class:`ActionNoiseSpec`)."""


def _check_scale(value: Any, name: str, low_open: bool = False) -> float:
    """``value`` checked to be a finite real ``>= 0`` (``> 0`` with ``low_open``), not a bool;
    returned as given (an ``8000`` stays an int in the record)."""
    what = f"a finite number in {'(' if low_open else '['}0.0, inf)"
    problem = ValueError(f"hyperparameter 'action_noise.{name}' must be {what}, got {value!r}")
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise problem
    number = float(value)
    if not math.isfinite(number) or number < 0 or (low_open and number == 0):
        raise problem
    # Keep an integer an integer: the record shows what was given.
    return int(value) if isinstance(value, numbers.Integral) else number


@dataclass(frozen=True)
class ActionNoiseSpec:
    """The exploration noise of the hyperparameters' ``action_noise`` section, checked on
    construction (each message names the field and its range).

    :param type: ``normal`` (Gaussian) or ``ornstein_uhlenbeck``.
    :param sigma: its standard deviation per action entry (>= 0).
    :param decay_episodes: joint episodes over which its scale moves linearly from
        ``initial_scale`` to ``final_scale`` (:class:`ScheduledActionNoise`, the authors'
        schedule); ``None``: a constant scale of 1.
    :param initial_scale: scale at the start of training (>= 0).
    :param final_scale: scale after ``decay_episodes`` (>= 0).
    """

    type: str
    sigma: float = 0.1
    decay_episodes: float | None = None
    initial_scale: float = 1.0
    final_scale: float = 0.0

    def __post_init__(self) -> None:
        if self.type not in NOISES:
            raise ValueError(
                f"action_noise.type must be one of {sorted(NOISES)}, got {self.type!r}"
            )
        object.__setattr__(self, "sigma", _check_scale(self.sigma, "sigma"))
        if self.decay_episodes is not None:
            decay = _check_scale(self.decay_episodes, "decay_episodes", low_open=True)
            object.__setattr__(self, "decay_episodes", decay)
        for name in ("initial_scale", "final_scale"):
            object.__setattr__(self, name, _check_scale(getattr(self, name), name))

    @classmethod
    def from_mapping(cls, values: Any) -> ActionNoiseSpec:
        """The spec of a YAML mapping; ValueError naming an unknown key or a bad value."""
        if not isinstance(values, dict) or values.get("type") not in NOISES:
            raise ValueError(
                f"action_noise must be a mapping with type in {sorted(NOISES)}, got {values!r}"
            )
        unknown = sorted(set(values) - NOISE_KEYS)
        if unknown:
            raise ValueError(f"action_noise: unknown key(s) {unknown}; known: {sorted(NOISE_KEYS)}")
        return cls(**values)

    def to_dict(self) -> dict[str, Any]:
        """The YAML mapping of this spec (``from_mapping`` reads it back to an equal spec)."""
        values: dict[str, Any] = {"type": self.type, "sigma": self.sigma}
        if self.decay_episodes is not None:
            values["decay_episodes"] = self.decay_episodes
        # The scales whenever a schedule uses them or they were set: the record is the spec.
        for name, default in (("initial_scale", 1.0), ("final_scale", 0.0)):
            value = getattr(self, name)
            if self.decay_episodes is not None or value != default:
                values[name] = value
        return values

    def build(
        self, action_shape: tuple[int, ...], env_copies: int = 1, episode_length: int = 25
    ) -> ActionNoise:
        """The SB3 noise of one VecEnv slot's action.

        :param action_shape: ``(2,)`` per UAV, ``(N, 2)`` for the centralized view.
        :param env_copies: env copies stepped in parallel; one noise call per vector step.
        :param episode_length: slots per episode, to turn ``decay_episodes`` into calls.
        """
        base = NOISES[self.type](
            mean=np.zeros(action_shape), sigma=np.full(action_shape, float(self.sigma))
        )
        if self.decay_episodes is None:
            return base
        # One noise call per vector step; each vector step advances every copy by one slot.
        decay_steps = max(1, math.ceil(float(self.decay_episodes) * episode_length / env_copies))
        return ScheduledActionNoise(
            base,
            decay_steps,
            initial_scale=float(self.initial_scale),
            final_scale=float(self.final_scale),
        )


class ScheduledActionNoise(ActionNoise):
    """``base_noise()`` times a scale that moves linearly from ``initial_scale`` to
    ``final_scale`` over the first ``decay_steps`` calls and then stays at ``final_scale``.

    One call is one SB3 step of one env slot: with ``n_envs`` slots SB3 wraps the noise in a
    ``VectorizedActionNoise`` that deep-copies it per slot, so each copy counts the vector
    steps. ``sb3_uav.learners.factory.sb3_kwargs`` converts a decay given in episodes to these
    steps.

    :param base_noise: the noise to scale (e.g. ``NormalActionNoise``).
    :param decay_steps: calls over which the scale moves (>= 1).
    :param initial_scale: scale of the first call (>= 0).
    :param final_scale: scale after ``decay_steps`` calls (>= 0).
    """

    def __init__(
        self,
        base_noise: ActionNoise,
        decay_steps: int,
        initial_scale: float = 1.0,
        final_scale: float = 0.0,
    ) -> None:
        super().__init__()
        if not isinstance(base_noise, ActionNoise):
            raise TypeError(f"base_noise must be an SB3 ActionNoise, got {type(base_noise)}")
        decay_steps = check_positive_int(decay_steps, "decay_steps")
        for name, value in (("initial_scale", initial_scale), ("final_scale", final_scale)):
            if not np.isfinite(value) or value < 0:
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        self.base_noise = base_noise
        self.decay_steps = int(decay_steps)
        self.initial_scale = float(initial_scale)
        self.final_scale = float(final_scale)
        self.num_calls = 0

    @property
    def scale(self) -> float:
        """The scale the next call applies."""
        progress = min(self.num_calls / self.decay_steps, 1.0)
        return self.initial_scale + progress * (self.final_scale - self.initial_scale)

    def __call__(self) -> np.ndarray:
        scale = self.scale
        self.num_calls += 1
        return scale * self.base_noise()

    def reset(self) -> None:
        """Reset the base noise's state (an OU process) at an episode end; the schedule goes on."""
        self.base_noise.reset()

    def __repr__(self) -> str:
        return (
            f"ScheduledActionNoise({self.base_noise!r}, decay_steps={self.decay_steps}, "
            f"initial_scale={self.initial_scale}, final_scale={self.final_scale})"
        )


class BatchedActionNoise(VectorizedActionNoise):
    """SB3's ``VectorizedActionNoise`` (one noise per VecEnv slot, each its own copy) whose
    call draws the slots' Gaussian noise in one ``np.random.normal`` call.

    When every slot's noise is a ``NormalActionNoise`` or a :class:`ScheduledActionNoise` of
    one, a call returns what SB3's per-slot loop returns, bit for bit: NumPy's legacy
    generator draws the same normals in the same order whether it is asked for them slot by
    slot or all at once, each slot's ``mean + sigma * z`` is cast to its dtype and scaled in
    that dtype, as each noise does, and each schedule advances by one call. Any other noise
    (an Ornstein-Uhlenbeck process) is drawn slot by slot, as SB3 does.
    """

    @classmethod
    def from_vectorized(cls, noise: VectorizedActionNoise) -> BatchedActionNoise:
        """The same slots' noises (their state and schedules, not copies) drawn in batch."""
        batched = cls.__new__(cls)
        batched.n_envs = noise.n_envs
        batched.base_noise = noise.base_noise
        # Not through the setter, which would reset them: they go on as they are.
        batched._noises = list(noise.noises)
        return batched

    def __call__(self) -> np.ndarray:
        noises = self.noises
        normals: list[NormalActionNoise] = []
        scheduled: list[ScheduledActionNoise] = []
        for noise in noises:
            if type(noise) is ScheduledActionNoise:
                scheduled.append(noise)
                noise = noise.base_noise
            if type(noise) is not NormalActionNoise:
                return super().__call__()
            normals.append(noise)
        dtype = normals[0]._dtype
        if any(noise._dtype != dtype for noise in normals) or 0 < len(scheduled) < len(noises):
            return super().__call__()
        means = np.stack([noise._mu for noise in normals])
        sigmas = np.stack([noise._sigma for noise in normals])
        # As each NormalActionNoise: np.random.normal(mu, sigma).astype(dtype), slot by slot.
        draws = np.random.normal(means, sigmas).astype(dtype)  # noqa: NPY002 (SB3's stream)
        if not scheduled:
            return draws
        scales = [noise.scale for noise in scheduled]
        for noise in scheduled:
            noise.num_calls += 1
        # A Python float times an array of ``dtype`` is computed in ``dtype``, per slot.
        factors = np.array(scales).astype(draws.dtype)
        return draws * factors.reshape(-1, *([1] * (draws.ndim - 1)))
