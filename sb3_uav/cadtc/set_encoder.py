"""A permutation-invariant (Deep Sets) encoder of a UAV's local observation.

The local observation lists its ``observed_sensors`` nearest SNs and ``observed_uavs``
nearest UAVs as fixed-order blocks (``sb3_uav.envs.observation``). An MLP over that vector
must learn the same thing once per slot, and its input grows with the counts. This encoder
reads each SN block ``(dx, dy, aoi)`` with one shared MLP ``phi_SN`` and each UAV block
``(dx, dy)`` with another ``phi_UAV``, pools each set by its masked mean and max (an empty slot,
``valid = 0``, counts for nothing), and maps ``[own position, pooled SNs, pooled UAVs]`` through
an MLP ``rho`` (Zaheer et al., Deep Sets). Its output does not change when the blocks are
permuted, and its weights do not depend on the counts, so ``observed_sensors`` can be any count
up to K.

Two ways in:

- :class:`SetFeaturesExtractor`, an SB3 features extractor over the local view (IPPO, DDPG):
  ``policy_kwargs: {features_extractor_class: sets}``;
- CADTC's message encoder (``CADTCExtractor(observation_encoder="sets")``): each message
  ``m_j = e(o_j)`` is then this encoder's output, with ``encoder_arch`` as ``rho``'s sizes.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch as th
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, create_mlp
from torch import nn

from sb3_uav.envs.observation import OWN_FEATURES, SENSOR_FEATURES, UAV_FEATURES
from sb3_uav.envs.validation import check_int


def _sizes(values: Sequence[int], what: str) -> list[int]:
    if isinstance(values, str) or not isinstance(values, Sequence) or not values:
        raise ValueError(f"{what} must be a non-empty list of sizes, got {values!r}")
    return [check_int(size, f"{what} entries", 1) for size in values]


class ObservationSetEncoder(nn.Module):
    """Deep Sets encoder of local observations ``(..., d)`` into ``(..., output_arch[-1])``.

    :param observed_sensors: SN blocks in the observation (``config.observed_sensors``).
    :param observed_uavs: UAV blocks in the observation (``config.observed_uavs``).
    :param element_arch: hidden sizes of ``phi_SN`` and ``phi_UAV``.
    :param output_arch: hidden sizes of ``rho``; the last is the output size.
    :param activation_fn: activation of every layer.
    """

    def __init__(
        self,
        observed_sensors: int,
        observed_uavs: int,
        element_arch: Sequence[int] = (64, 64),
        output_arch: Sequence[int] = (128, 128),
        activation_fn: type[nn.Module] = nn.ReLU,
    ) -> None:
        super().__init__()
        self.observed_sensors = check_int(observed_sensors, "observed_sensors", 1)
        self.observed_uavs = check_int(observed_uavs, "observed_uavs", 0)
        element = _sizes(element_arch, "element_arch")
        output = _sizes(output_arch, "output_arch")
        # The valid flag masks a block; the rest are its features.
        self.sensor_phi = nn.Sequential(
            *create_mlp(SENSOR_FEATURES - 1, -1, element, activation_fn)
        )
        self.uav_phi = nn.Sequential(*create_mlp(UAV_FEATURES - 1, -1, element, activation_fn))
        pooled = 2 * element[-1] * (1 + (self.observed_uavs > 0))
        self.rho = nn.Sequential(*create_mlp(OWN_FEATURES + pooled, -1, output, activation_fn))
        self.output_size = output[-1]
        self.input_size = (
            OWN_FEATURES
            + SENSOR_FEATURES * self.observed_sensors
            + UAV_FEATURES * self.observed_uavs
        )

    @staticmethod
    def _pool(features: th.Tensor, valid: th.Tensor) -> th.Tensor:
        """Masked mean and max over the set axis ``-2``; zeros for an empty set."""
        count = valid.sum(dim=-2)
        mean = (features * valid).sum(dim=-2) / count.clamp(min=1.0)
        masked = features.masked_fill(valid <= 0.5, float("-inf"))
        largest = th.where(count > 0.5, masked.amax(dim=-2), th.zeros_like(mean))
        return th.cat((mean, largest), dim=-1)

    def forward(self, observations: th.Tensor) -> th.Tensor:
        if observations.shape[-1] != self.input_size:
            raise ValueError(
                f"observations of size {observations.shape[-1]}; this encoder reads "
                f"{self.observed_sensors} SN and {self.observed_uavs} UAV blocks "
                f"({self.input_size} entries)"
            )
        lead = observations.shape[:-1]
        own = observations[..., :OWN_FEATURES]
        start, stop = OWN_FEATURES, OWN_FEATURES + SENSOR_FEATURES * self.observed_sensors
        sensors = observations[..., start:stop].reshape(*lead, self.observed_sensors, -1)
        parts = [own, self._pool(self.sensor_phi(sensors[..., :3]), sensors[..., 3:])]
        if self.observed_uavs > 0:
            uavs = observations[..., stop:].reshape(*lead, self.observed_uavs, -1)
            parts.append(self._pool(self.uav_phi(uavs[..., :2]), uavs[..., 2:]))
        return self.rho(th.cat(parts, dim=-1))


class SetFeaturesExtractor(BaseFeaturesExtractor):
    """The SB3 features extractor of a local-view policy: :class:`ObservationSetEncoder` over
    its local observation (``policy_kwargs: {features_extractor_class: sets}``; the SN count
    comes from the scenario, ``features_extractor_kwargs.observed_sensors``).

    :param observation_space: the flat local-observation Box.
    :param observed_sensors: SN blocks in the observation; the UAV blocks are the rest.
    :param element_arch: as :class:`ObservationSetEncoder`'s.
    :param output_arch: as :class:`ObservationSetEncoder`'s (the features' size is its last).
    :param activation_fn: as :class:`ObservationSetEncoder`'s.
    """

    def __init__(
        self,
        observation_space: spaces.Box,
        observed_sensors: int,
        element_arch: Sequence[int] = (64, 64),
        output_arch: Sequence[int] = (128, 128),
        activation_fn: type[nn.Module] = nn.ReLU,
    ) -> None:
        size = int(observation_space.shape[0]) if observation_space.shape else 0
        rest = size - OWN_FEATURES - SENSOR_FEATURES * int(observed_sensors)
        if rest < 0 or rest % UAV_FEATURES:
            raise ValueError(
                f"a local observation of {size} entries does not hold {observed_sensors} SN "
                "blocks and whole UAV blocks: is observed_sensors the scenario's?"
            )
        encoder = ObservationSetEncoder(
            observed_sensors, rest // UAV_FEATURES, element_arch, output_arch, activation_fn
        )
        super().__init__(observation_space, encoder.output_size)
        self.encoder = encoder

    def forward(self, observations: th.Tensor) -> th.Tensor:
        return self.encoder(observations)


FEATURES_EXTRACTORS: dict[str, type[BaseFeaturesExtractor]] = {"sets": SetFeaturesExtractor}
"""Features extractors a hyperparameter file names (``policy_kwargs.features_extractor_class``)."""
