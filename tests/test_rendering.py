"""Rendering: rgb_array frames, render_mode validation and the episode GIF."""

from __future__ import annotations

import gymnasium
import imageio.v3 as iio
import numpy as np
import pytest
from sb3_uav.envs import uav_aoi_v0
from sb3_uav.envs.uav_aoi.rendering import save_episode_gif

from sb3_uav import envs


def hover_policy(observations: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return {agent: np.zeros(2, dtype=np.float32) for agent in observations}


def test_rgb_array_frame_shape_and_change_when_uavs_move():
    env = uav_aoi_v0.parallel_env(render_mode="rgb_array", num_uavs=2, wind_std_mps=0.0)
    env.reset(seed=0, options={"uav_positions": [[20.0, 20.0], [100.0, 100.0]]})
    first = env.render()
    assert first.ndim == 3 and first.shape[2] == 3 and first.dtype == np.uint8
    assert first.shape[0] > 100 and first.shape[1] > 100
    assert first.std() > 0  # not a blank image
    env.step({"uav_0": np.array([1.0, 0.0]), "uav_1": np.array([0.0, 1.0])})
    second = env.render()
    assert second.shape == first.shape
    assert np.any(second != first)
    env.close()


def test_render_without_a_mode_returns_none():
    env = uav_aoi_v0.parallel_env()
    env.reset(seed=0)
    assert env.render() is None
    env.close()


@pytest.mark.parametrize("mode", ["rgb", "ansi", ""])
# gymnasium.make warns about the unknown mode before the env itself refuses it.
@pytest.mark.filterwarnings("ignore:.*not in the possible render_modes")
def test_bad_render_mode_raises(mode):
    with pytest.raises(ValueError, match="render_mode"):
        uav_aoi_v0.parallel_env(render_mode=mode)
    with pytest.raises(ValueError, match="render_mode"):
        gymnasium.make(envs.CENTRALIZED_ENV_ID, render_mode=mode)


def test_centralized_view_renders_rgb_frames():
    env = gymnasium.make(envs.CENTRALIZED_ENV_ID, render_mode="rgb_array").unwrapped
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape[2] == 3
    env.close()


def test_save_episode_gif_writes_one_frame_per_slot_plus_the_start(tmp_path):
    env = uav_aoi_v0.parallel_env(render_mode="rgb_array", episode_length=3)
    path = save_episode_gif(env, hover_policy, tmp_path / "sub" / "episode.gif", seed=0)
    assert path == tmp_path / "sub" / "episode.gif" and path.exists()
    frames = iio.imread(path, index=None)
    assert frames.shape[0] == 3 + 1
    assert frames.shape[-1] in (3, 4)
    env.close()


def test_save_episode_gif_needs_rgb_array_mode(tmp_path):
    with pytest.raises(ValueError, match="rgb_array"):
        save_episode_gif(uav_aoi_v0.parallel_env(), hover_policy, tmp_path / "x.gif")
