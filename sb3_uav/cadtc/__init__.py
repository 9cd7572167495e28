"""CADTC: communication-assisted decentralized trajectory control (TD3/DDPG policies)."""

from sb3_uav.cadtc.policies import (
    CADTCActorCriticPolicy,
    CADTCExtractor,
    CADTCnoSCPolicy,
    CADTCPolicy,
    LocalObservationExtractor,
    MaskedBiGRU,
)

__all__ = [
    "CADTCActorCriticPolicy",
    "CADTCExtractor",
    "CADTCPolicy",
    "CADTCnoSCPolicy",
    "LocalObservationExtractor",
    "MaskedBiGRU",
]
