"""sb3-uav: Stable-Baselines3 tools for cooperative multi-UAV data collection."""

__version__ = "0.1.0"
