"""Slot bookkeeping shared by the project's VecEnvs: copies x slots, and their seeds."""

from __future__ import annotations

from typing import Any

import numpy as np

from sb3_uav.envs.validation import check_seed


class CopySlots:
    """``split_slots``/``merge_slots`` of a VecEnv whose ``num_envs`` slots are ``num_copies``
    env copies of ``slots_per_env`` slots each, copy-major (slot ``s`` is slot ``s % k`` of
    copy ``s // k``)."""

    num_envs: int
    num_copies: int
    slots_per_env: int

    def split_slots(self, array: np.ndarray) -> np.ndarray:
        """``(num_envs, ...)`` -> ``(n_envs, slots_per_env, ...)``: ``out[i, n]`` is the n-th
        slot of copy i (UAV or agent n in the per-agent views)."""
        array = np.asarray(array)
        if array.shape[:1] != (self.num_envs,):
            raise ValueError(
                f"expected a leading dimension of num_envs={self.num_envs}, got {array.shape}"
            )
        return array.reshape(self.num_copies, self.slots_per_env, *array.shape[1:])

    def merge_slots(self, array: np.ndarray) -> np.ndarray:
        """``(n_envs, slots_per_env, ...)`` -> ``(num_envs, ...)``, the inverse of
        :meth:`split_slots`."""
        array = np.asarray(array)
        if array.shape[:2] != (self.num_copies, self.slots_per_env):
            raise ValueError(
                f"expected leading dimensions (n_envs, slots_per_env)=({self.num_copies}, "
                f"{self.slots_per_env}), got {array.shape}"
            )
        return array.reshape(self.num_envs, *array.shape[2:])


def vec_env_seed(seed: Any) -> int:
    """``seed`` as an int (>= 0); ``None`` draws one from the global ``np.random``, as SB3's
    ``VecEnv.seed`` does, so SB3's ``set_random_seed`` makes it reproducible."""
    checked = check_seed(seed)
    if checked is None:
        return int(np.random.randint(0, np.iinfo(np.uint32).max, dtype=np.uint32))  # noqa: NPY002
    return checked
