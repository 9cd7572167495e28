"""CADTC: communication-assisted decentralized trajectory control (TD3/DDPG policies)."""

from sb3_uav.cadtc.policies import (
    CADTCActorCriticPolicy,
    CADTCExtractor,
    CADTCnoSCPolicy,
    CADTCPolicy,
    LocalObservationExtractor,
    MaskedBiGRU,
)
from sb3_uav.cadtc.set_encoder import (
    FEATURES_EXTRACTORS,
    ObservationSetEncoder,
    SetFeaturesExtractor,
)

__all__ = [
    "FEATURES_EXTRACTORS",
    "CADTCActorCriticPolicy",
    "CADTCExtractor",
    "CADTCPolicy",
    "CADTCnoSCPolicy",
    "LocalObservationExtractor",
    "MaskedBiGRU",
    "ObservationSetEncoder",
    "SetFeaturesExtractor",
]
