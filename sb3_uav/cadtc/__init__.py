"""CADTC: communication-assisted decentralized trajectory control (TD3/DDPG policies)."""

from sb3_uav.cadtc.policies import (
    CADTCExtractor,
    CADTCnoSCPolicy,
    CADTCPolicy,
    LocalObservationExtractor,
    MaskedBiGRU,
)

__all__ = [
    "CADTCExtractor",
    "CADTCPolicy",
    "CADTCnoSCPolicy",
    "LocalObservationExtractor",
    "MaskedBiGRU",
]
