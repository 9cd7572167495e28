"""MAPPO: PPO with a decentralized actor and a value function on the global state."""

from sb3_uav.mappo.policies import MAPPOPolicy, WithoutStateExtractor

__all__ = ["MAPPOPolicy", "WithoutStateExtractor"]
