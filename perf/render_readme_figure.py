"""Render the README's picture: one held-out episode of the auction baseline, last frame.

The frame is the env's ``rgb_array`` rendering (``envs/uav_aoi/rendering.py``): UAVs with
their range and trail, sensors coloured by their AoI, and a legend naming the marks.

Run: ``python perf/render_readme_figure.py docs/images/auction_episode.png``
"""

from __future__ import annotations

import sys

import imageio.v3 as iio
from sb3_uav.envs import uav_aoi_v0

from sb3_uav.baselines.heuristics import AuctionPolicy


def main(path: str) -> None:
    env = uav_aoi_v0.parallel_env(render_mode="rgb_array")
    policy = AuctionPolicy(env.config)
    observations, _ = env.reset(seed=1_000_000)
    while env.agents:
        rows = [observations[agent] for agent in env.agents]
        actions, _ = policy.predict(rows)
        observations, *_ = env.step(dict(zip(env.agents, actions, strict=True)))
    iio.imwrite(path, env.render())


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "docs/images/auction_episode.png")
