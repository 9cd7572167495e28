"""Lost, stale and noisy messages: a channel model on the joint observation.

CADTC's messages travel as observations (``joint_observation``): agent n's joint
observation holds the local observations ``o_j`` of its nearest neighbours, from which it
computes their messages. :class:`MessageChannel` says how that exchange fails:

- **loss** ``p``: each neighbour message is dropped, independently, with probability ``p``:
  its block is zeroed and its valid flag set to 0, exactly as a missing neighbour is, so the
  CADTC extractor's masked bi-GRU skips it;
- **delay** ``d`` slots: a message carries the neighbour's local observation from ``d``
  slots earlier (which neighbours are heard, and the mask, follow the current positions). In
  the first ``d`` slots of an episode the earliest observation available, that of the reset,
  is sent instead;
- **noise** ``s``: additive Gaussian noise of std ``s`` on every entry of a delivered
  message, clipped to the local observation space's bounds, so the joint observation stays
  inside its space. Observations are normalised (``sb3_uav.envs.observation``), so ``s`` is
  in units of the observation's ranges ([0, 1] or [-1, 1]).

A message is delayed first, then noised, then dropped; the own observation ``o_n`` is never
touched. :class:`MessageLink` applies a channel to a batch, step after step: it keeps the
local observations the delay needs and owns one generator, seeded from the env's seed
(``seed``), that draws the drops and the noise for all ``(B, N, M)`` messages at once. Its
draws have the same shapes whatever the policy does, so two policies evaluated with the same
seed see the same drops and noise (common random numbers).

Numpy only, like the rest of ``sb3_uav.envs``.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..validation import check_non_negative_int
from .joint_observation import JointObservationLayout, joint_observations

__all__ = ["MessageChannel", "MessageLink"]

_CHANNEL_STREAM = 0x6D736763
"""Spawn key of the channel's generator: the env's seed gives a stream apart from the one
that draws its layouts (``seeding.np_random(seed)``)."""


@dataclass(frozen=True)
class MessageChannel:
    """How neighbour messages reach a UAV: lost, late and noisy.

    :param loss: probability in [0, 1] that a neighbour message is dropped (its block zeroed,
        its valid flag 0).
    :param delay_slots: integer >= 0, slots a message is late: it carries the neighbour's
        local observation from that many slots earlier (the reset's in an episode's first
        ``delay_slots`` slots).
    :param noise_std: std >= 0 of the additive Gaussian noise on a delivered message's
        entries, which are then clipped to the observation space's bounds.
    """

    loss: float = 0.0
    delay_slots: int = 0
    noise_std: float = 0.0

    def __post_init__(self) -> None:
        loss = _real("loss", self.loss)
        if not 0.0 <= loss <= 1.0:
            raise ValueError(f"loss must be a probability in [0, 1], got {self.loss!r}")
        check_non_negative_int(self.delay_slots, "delay_slots")
        noise_std = _real("noise_std", self.noise_std)
        if not 0.0 <= noise_std < math.inf:
            raise ValueError(f"noise_std must be a finite number >= 0, got {self.noise_std!r}")
        object.__setattr__(self, "loss", loss)
        object.__setattr__(self, "delay_slots", int(self.delay_slots))
        object.__setattr__(self, "noise_std", noise_std)

    @property
    def is_perfect(self) -> bool:
        """Whether every message arrives on time and exact (the joint observation unchanged)."""
        return self.loss == 0.0 and self.delay_slots == 0 and self.noise_std == 0.0

    def to_dict(self) -> dict[str, Any]:
        """The fields as plain Python values (what a run's YAML records)."""
        return {"loss": self.loss, "delay_slots": self.delay_slots, "noise_std": self.noise_std}

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> MessageChannel:
        """A channel from :meth:`to_dict`'s mapping; ValueError naming an unknown field.

        :param values: a mapping of some of the fields.
        """
        if not isinstance(values, Mapping):
            raise ValueError(
                "a message channel must be a mapping of loss, delay_slots and noise_std, got "
                f"{type(values).__name__}"
            )
        unknown = sorted(set(values) - {"loss", "delay_slots", "noise_std"}, key=str)
        if unknown:
            raise ValueError(
                f"unknown MessageChannel fields {unknown}; valid: loss, delay_slots, noise_std"
            )
        return cls(**values)

    def describe(self) -> str:
        """One line for tables and notes, e.g. ``"loss 0.3, delay 1 slot, noise std 0"``."""
        slots = "slot" if self.delay_slots == 1 else "slots"
        return (
            f"message loss {self.loss:g}, delay {self.delay_slots} {slots}, "
            f"noise std {self.noise_std:g}"
        )


def _real(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or math.isnan(value):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    return float(value)


class MessageLink:
    """A :class:`MessageChannel` applied to the joint observations of a batch over an episode.

    Call :meth:`observe` once per slot with the batch's local observations, UAV positions and
    time step (0 right after a reset, which starts the delay's history afresh); calling it
    again at the same time step observes the same state anew (fresh drops and noise, the
    history unchanged).

    :param channel: the channel.
    :param layout: the joint observation's layout (local size d, M neighbour slots).
    :param local_low: the local observation's lower bounds ``(d,)``; noisy messages are
        clipped to them.
    :param local_high: its upper bounds ``(d,)``.
    :param seed: seed of the link's generator (the env's seed: a stream apart from its
        layout generator's); ``None``: fresh entropy.
    """

    def __init__(
        self,
        channel: MessageChannel,
        layout: JointObservationLayout,
        local_low: np.ndarray,
        local_high: np.ndarray,
        seed: int | None = None,
    ) -> None:
        if not isinstance(channel, MessageChannel):
            raise ValueError(f"channel must be a MessageChannel, got {type(channel).__name__}")
        self.channel = channel
        self.layout = layout
        self.local_low = np.asarray(local_low, dtype=np.float32)
        self.local_high = np.asarray(local_high, dtype=np.float32)
        if self.local_low.shape != (layout.local_size,) or self.local_high.shape != (
            layout.local_size,
        ):
            raise ValueError(
                f"local_low and local_high must have shape ({layout.local_size},), got "
                f"{self.local_low.shape} and {self.local_high.shape}"
            )
        self._history: list[np.ndarray] = []
        self._time_step: int | None = None
        self.seed(seed)

    def seed(self, seed: int | None) -> None:
        """Seed the generator of the drops and the noise.

        :param seed: integer >= 0 (the env's seed), or None for fresh entropy.
        """
        if seed is None:
            self.np_random = np.random.default_rng()
            return
        if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
            raise ValueError(f"seed must be None or an integer >= 0, got {seed!r}")
        sequence = np.random.SeedSequence(int(seed), spawn_key=(_CHANNEL_STREAM,))
        self.np_random = np.random.default_rng(sequence)

    def observe(
        self, local_obs: np.ndarray, uav_positions_m: np.ndarray, time_step: int
    ) -> np.ndarray:
        """Joint observations ``(B, N, (M + 1) d + M)`` as received through the channel.

        :param local_obs: the local observations ``(B, N, d)`` at ``time_step``.
        :param uav_positions_m: UAV positions ``(B, N, 2)``, which pick the neighbours.
        :param time_step: slots since the reset (all copies share one clock).
        """
        sent = self._remember(np.asarray(local_obs, dtype=np.float32), int(time_step))
        return joint_observations(
            local_obs, uav_positions_m, self.layout.num_neighbours, sent=sent, deliver=self._deliver
        )

    def core_observations(self, core: Any) -> np.ndarray:
        """:meth:`observe` of a ``UAVAoIBatch`` in its current state (an ``observation_fn`` of
        ``sb3_uav.evaluation.evaluate_on_heldout``)."""
        return self.observe(core.observe(), core.uav_positions_m, core.time_step)

    def _remember(self, local_obs: np.ndarray, time_step: int) -> np.ndarray:
        """Record ``local_obs`` at ``time_step``; the observations the messages carry now."""
        delay = self.channel.delay_slots
        if time_step == 0 or not self._history or self._time_step is None:
            self._history = [local_obs]
        elif time_step == self._time_step + 1:
            self._history = [*self._history, local_obs][-(delay + 1) :]
        elif time_step != self._time_step:
            raise ValueError(
                f"the message link saw time step {self._time_step} and now {time_step}: "
                "observe every slot of an episode, from its reset (time step 0)"
            )
        self._time_step = time_step
        # The oldest kept: d slots back, or the reset's while fewer than d slots have passed.
        return self._history[0]

    def _deliver(self, messages: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Noise then drops on the ``(B, N, M, d)`` messages of neighbours marked ``valid``."""
        channel = self.channel
        if channel.noise_std > 0.0:
            noise = self.np_random.normal(0.0, channel.noise_std, size=messages.shape)
            messages = np.clip(messages + noise, self.local_low, self.local_high)
        if channel.loss > 0.0:
            valid = valid & (self.np_random.random(valid.shape) >= channel.loss)
        return messages, valid
