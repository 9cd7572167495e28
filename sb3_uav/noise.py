"""Exploration noise with a schedule: the CADTC authors' linearly decaying noise scale.

The authors' code multiplies its exploration noise by a scale that falls linearly from 1 to 0
over the first 20,000 of 50,000 episodes, then explores no more. SB3's action noises have a
fixed scale; :class:`ScheduledActionNoise` wraps any of them with such a schedule and is an
ordinary SB3 ``ActionNoise``: pass it as ``action_noise=`` to TD3/DDPG/MADDPG. It is saved and
loaded with the model (SB3 pickles ``action_noise``), so a resumed run continues the schedule
where it stopped.
"""

from __future__ import annotations

import numpy as np
from stable_baselines3.common.noise import ActionNoise

from sb3_uav.envs.validation import check_positive_int

__all__ = ["ScheduledActionNoise"]


class ScheduledActionNoise(ActionNoise):
    """``base_noise()`` times a scale that moves linearly from ``initial_scale`` to
    ``final_scale`` over the first ``decay_steps`` calls and then stays at ``final_scale``.

    One call is one SB3 step of one env slot: with ``n_envs`` slots SB3 wraps the noise in a
    ``VectorizedActionNoise`` that deep-copies it per slot, so each copy counts the vector
    steps. ``sb3_uav.learners.sb3_kwargs`` converts a decay given in episodes to these steps.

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
