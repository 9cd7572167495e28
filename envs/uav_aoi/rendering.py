"""Rendering of a layout (matplotlib, off-screen for ``rgb_array``) and animated GIFs.

Sensors are coloured by their AoI (scale 1 .. T + 1), each UAV carries a circle of radius
``comm_radius_m`` (the SNs it can serve lie inside) and the trail of its past positions; a
legend under the map names the marks.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..config import UAVAoIConfig


class UAVAoIRenderer:
    """Draws frames of one env; ``human`` mode shows them in a matplotlib window.

    :param config: the scenario being drawn.
    :param render_mode: ``"rgb_array"`` or ``"human"``.
    :param size_px: width and height of an ``rgb_array`` frame.
    """

    def __init__(self, config: UAVAoIConfig, render_mode: str, size_px: int = 480) -> None:
        import matplotlib

        if render_mode == "rgb_array":
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure

            self._figure = Figure(figsize=(size_px / 100, size_px / 100), dpi=100)
            FigureCanvasAgg(self._figure)
        else:
            import matplotlib.pyplot as plt

            plt.ion()
            self._figure = plt.figure(figsize=(6, 6))
        self._matplotlib = matplotlib
        self.config = config
        self.render_mode = render_mode

    def render(
        self,
        uav_positions_m: np.ndarray,
        sensor_positions_m: np.ndarray,
        aoi_slots: np.ndarray,
        trail_m: np.ndarray | None,
        time_step: int,
    ) -> np.ndarray | None:
        """Draw the layout; return an ``(H, W, 3)`` uint8 frame in ``rgb_array`` mode.

        :param trail_m: past UAV positions ``(T_so_far, N, 2)`` or ``None``.
        """
        from matplotlib.lines import Line2D
        from matplotlib.patches import Circle

        cfg = self.config
        fig = self._figure
        fig.clear()
        # Figure fractions: room on the left for the y label and below for the legend.
        ax = fig.add_axes((0.12, 0.21, 0.7, 0.7))
        ax.set_xlim(0, cfg.area_size_m)
        ax.set_ylim(0, cfg.area_size_m)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_title(f"slot {time_step}/{cfg.episode_length}   mean AoI {aoi_slots.mean():.2f}")
        if trail_m is not None and len(trail_m) > 1:
            for n in range(trail_m.shape[1]):
                ax.plot(trail_m[:, n, 0], trail_m[:, n, 1], "-", color=f"C{n % 10}", alpha=0.6)
        for n, (x, y) in enumerate(uav_positions_m):
            ax.add_patch(
                Circle((x, y), cfg.comm_radius_m, color=f"C{n % 10}", alpha=0.15, linewidth=0)
            )
        ax.scatter(
            uav_positions_m[:, 0],
            uav_positions_m[:, 1],
            marker="^",
            s=90,
            c=[f"C{n % 10}" for n in range(len(uav_positions_m))],
            edgecolors="k",
            zorder=3,
        )
        points = ax.scatter(
            sensor_positions_m[:, 0],
            sensor_positions_m[:, 1],
            c=aoi_slots,
            cmap="inferno_r",
            vmin=1,
            vmax=cfg.episode_length + 1,
            s=40,
            marker="o",
            edgecolors="k",
            zorder=2,
            clip_on=False,
        )
        colorbar_ax = fig.add_axes((0.85, 0.21, 0.03, 0.7))
        fig.colorbar(points, cax=colorbar_ax, label="sensor AoI (slots)")
        # matplotlib's stub of Norm.__call__ takes only arrays; Normalize takes a number too.
        middle = points.cmap(points.norm((1 + cfg.episode_length + 1) / 2))  # type: ignore[arg-type]
        handles = [
            Line2D(
                [],
                [],
                ls="none",
                marker="^",
                ms=9,
                mfc="0.6",
                mec="k",
                label="UAV (one colour each)",
            ),
            Line2D([], [], color="0.4", alpha=0.6, label="UAV trail"),
            Line2D(
                [],
                [],
                ls="none",
                marker="o",
                ms=14,
                mfc="0.6",
                mec="none",
                alpha=0.3,
                label=f"UAV range ({cfg.comm_radius_m:g} m)",
            ),
            Line2D(
                [],
                [],
                ls="none",
                marker="o",
                ms=7,
                mfc=middle,
                mec="k",
                label="sensor (colour: AoI)",
            ),
        ]
        fig.legend(
            handles=handles,
            loc="lower center",
            ncol=2,
            fontsize="small",
            frameon=False,
            bbox_to_anchor=(0.5, 0.0),
        )
        if self.render_mode == "human":
            fig.canvas.draw_idle()
            fig.canvas.flush_events()
            return None
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        canvas = fig.canvas
        assert isinstance(canvas, FigureCanvasAgg)  # __init__ gives rgb_array figures one
        canvas.draw()
        return np.asarray(canvas.buffer_rgba())[..., :3].copy()

    def close(self) -> None:
        if self.render_mode == "human":
            import matplotlib.pyplot as plt

            plt.close(self._figure)


def save_episode_gif(
    env: Any,
    policy: Callable[[dict[str, np.ndarray]], dict[str, np.ndarray]],
    path: str | Path,
    seed: int | None = None,
    fps: int = 4,
    options: dict[str, Any] | None = None,
) -> Path:
    """Play one episode of a ParallelEnv made with ``render_mode="rgb_array"`` into a GIF.

    :param env: a ``uav_aoi_v0.parallel_env(render_mode="rgb_array")``.
    :param policy: maps the observation dict to the action dict.
    :param path: output file (``.gif``); parent folders are created.
    :param seed: reset seed; :param fps: frames per second; :param options: reset options.
    :return: the path written.
    """
    import imageio.v3 as iio

    if getattr(env, "render_mode", None) != "rgb_array":
        raise ValueError("save_episode_gif needs an env made with render_mode='rgb_array'")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    observations, _ = env.reset(seed=seed, options=options)
    frames = [env.render()]
    while env.agents:
        observations, *_ = env.step(policy(observations))
        frames.append(env.render())
    iio.imwrite(path, np.stack(frames), duration=1000 / fps, loop=0)
    return path
