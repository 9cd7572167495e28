"""MADDPG and MATD3 on the centralized env: decentralized shared actor, centralized critic."""

from sb3_uav.maddpg.maddpg import MADDPG, MATD3, make_centralized_vec_env
from sb3_uav.maddpg.policies import (
    CentralizedCritic,
    DecentralizedActor,
    MADDPGPolicy,
    agent_spaces,
)

MlpPolicy = MADDPGPolicy

__all__ = [
    "MADDPG",
    "MATD3",
    "CentralizedCritic",
    "DecentralizedActor",
    "MADDPGPolicy",
    "MlpPolicy",
    "agent_spaces",
    "make_centralized_vec_env",
]
