"""UAVMetricsCallback: the logged ``uav/...`` values, from infos chosen by hand.

The callback runs against a stand-in model (an env with ``num_envs`` slots and a real SB3
logger writing to a capturing output format), so every logged number can be worked out on
paper: per finished episode, the mean AoI over its slots, the mean energy over its slots and
UAVs, and the collisions and uploads summed over both.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest


def callback_on(num_slots: int, slots_per_env: int):
    """A UAVMetricsCallback initialised on a stand-in model; returns it and the list that
    receives every ``logger.dump``'s key-values, in order."""
    from stable_baselines3.common.logger import KVWriter, Logger

    from sb3_uav.training.callbacks import UAVMetricsCallback

    dumps: list[dict[str, float]] = []

    class Capture(KVWriter):
        def write(self, key_values, key_excluded, step=0) -> None:
            dumps.append(dict(key_values))

    model = SimpleNamespace(
        num_timesteps=0,
        logger=Logger(folder=None, output_formats=[Capture()]),
        get_env=lambda: SimpleNamespace(num_envs=num_slots),
    )
    callback = UAVMetricsCallback(slots_per_env=slots_per_env)
    callback.init_callback(model)
    callback.on_training_start({}, {})
    return callback, dumps


def step(callback, infos, dones) -> None:
    callback.model.num_timesteps += len(infos)
    callback.update_locals({"infos": infos, "dones": np.asarray(dones)})
    assert callback.on_step() is True


def uav(mean_aoi, energy, collided, served) -> dict:
    """One parameter-sharing slot's info: that UAV's scalars."""
    return {"mean_aoi": mean_aoi, "energy": energy, "collided": collided, "served": served}


def uav_metrics(dump: dict[str, float]) -> dict[str, float]:
    return {key: dump[key] for key in dump if key.startswith("uav/")}


def test_parameter_sharing_slots_log_each_copys_episode_when_it_ends():
    # Two env copies of N = 2 UAVs: slots [copy 0 UAV 0, copy 0 UAV 1, copy 1 UAV 0, copy 1
    # UAV 1]. Copy 0 ends episodes after steps 2 and 4, copy 1 after step 3: the copies'
    # episodes differ in length and start, so a step count shared by all copies, or one not
    # restarted at an episode's end, gives other numbers.
    callback, dumps = callback_on(num_slots=4, slots_per_env=2)
    step(
        callback,
        [
            uav(2.0, 0.5, True, 1),
            uav(2.0, 0.7, True, 0),
            uav(1.0, 0.2, False, 0),
            uav(1.0, 0.4, False, 2),
        ],
        [False, False, False, False],
    )
    step(
        callback,
        [
            uav(4.0, 0.3, False, 0),
            uav(4.0, 0.9, False, 1),
            uav(3.0, 0.6, False, 1),
            uav(3.0, 0.8, False, 0),
        ],
        [True, True, False, False],
    )
    callback.logger.dump(callback.model.num_timesteps)
    # Copy 0, steps 1-2: AoI (2 + 4) / 2 slots; energy (0.5 + 0.7 + 0.3 + 0.9) / 4 UAV-slots;
    # both UAVs collided in step 1; uploads 1 + 1.
    assert uav_metrics(dumps[-1]) == pytest.approx(
        {"uav/mean_aoi": 3.0, "uav/mean_energy": 0.6, "uav/collisions": 2.0, "uav/served": 2.0}
    )

    step(
        callback,
        [
            uav(1.0, 0.1, False, 0),
            uav(1.0, 0.1, False, 0),
            uav(8.0, 0.5, False, 0),
            uav(8.0, 0.5, True, 1),
        ],
        [False, False, True, True],
    )
    callback.logger.dump(callback.model.num_timesteps)
    # Copy 1, steps 1-3: AoI (1 + 3 + 8) / 3; energy (0.2 + 0.4 + 0.6 + 0.8 + 0.5 + 0.5) / 6;
    # one collision (step 3); uploads 2 + 1 + 1.
    assert uav_metrics(dumps[-1]) == pytest.approx(
        {"uav/mean_aoi": 4.0, "uav/mean_energy": 0.5, "uav/collisions": 1.0, "uav/served": 4.0}
    )

    step(
        callback,
        [
            uav(3.0, 0.2, True, 1),
            uav(3.0, 0.4, False, 1),
            uav(1.0, 0.9, False, 0),
            uav(1.0, 0.9, False, 0),
        ],
        [True, True, False, False],
    )
    callback.logger.dump(callback.model.num_timesteps)
    # Copy 0's second episode, steps 3-4 only: AoI (1 + 3) / 2; energy (0.1 + 0.1 + 0.2 +
    # 0.4) / 4; one collision; uploads 1 + 1.
    assert uav_metrics(dumps[-1]) == pytest.approx(
        {"uav/mean_aoi": 2.0, "uav/mean_energy": 0.2, "uav/collisions": 1.0, "uav/served": 2.0}
    )
    assert callback.episodes_logged == 3


def test_centralized_infos_over_the_uavs_and_episodes_averaged_over_a_dump():
    # Two copies of the centralized env (one slot each), N = 3 UAVs: infos hold arrays over
    # the UAVs. Both copies end a 2-step episode together; the dump averages the two.
    callback, dumps = callback_on(num_slots=2, slots_per_env=1)

    def joint(mean_aoi, energy, collided, served) -> dict:
        return uav(mean_aoi, np.array(energy), np.array(collided), np.array(served))

    step(
        callback,
        [
            joint(1.0, [0.3, 0.6, 0.9], [False, True, True], [1, 0, 0]),
            joint(2.0, [0.1, 0.1, 0.1], [False, False, False], [0, 0, 0]),
        ],
        [False, False],
    )
    # Nothing finished: nothing logged.
    callback.logger.dump(callback.model.num_timesteps)
    assert uav_metrics(dumps[-1]) == {}
    step(
        callback,
        [
            joint(5.0, [0.3, 0.3, 0.6], [False, False, False], [0, 2, 1]),
            joint(6.0, [0.1, 0.1, 0.1], [True, False, False], [0, 0, 1]),
        ],
        [True, True],
    )
    callback.logger.dump(callback.model.num_timesteps)
    # Copy 0: AoI (1 + 5) / 2 = 3, energy 3.0 / 6 = 0.5, 2 collisions, 4 uploads.
    # Copy 1: AoI (2 + 6) / 2 = 4, energy 0.6 / 6 = 0.1, 1 collision, 1 upload.
    assert uav_metrics(dumps[-1]) == pytest.approx(
        {"uav/mean_aoi": 3.5, "uav/mean_energy": 0.3, "uav/collisions": 1.5, "uav/served": 2.5}
    )
    assert callback.episodes_logged == 2


def test_slot_counts_that_do_not_split_into_copies_are_refused():
    from sb3_uav.training.callbacks import UAVMetricsCallback

    with pytest.raises(ValueError, match="slots_per_env must be >= 1"):
        UAVMetricsCallback(slots_per_env=0)
    with pytest.raises(ValueError, match="not a multiple of slots_per_env=2"):
        callback_on(num_slots=3, slots_per_env=2)
