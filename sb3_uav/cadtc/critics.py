"""A TD3/DDPG critic whose Q-networks normalise each hidden layer (``critic_layer_norm``).

LayerNorm in the critic keeps its features bounded when it is updated many times per sample,
the regime of high update-to-data ratios (Ball et al. 2023, "Efficient Online Reinforcement
Learning with Offline Data"; Nauman et al. 2024, "Overestimation, Overfitting, and
Plasticity in Actor-Critic"). Each hidden layer is ``Linear -> LayerNorm -> activation``;
the output layer stays a plain ``Linear``.
"""

from __future__ import annotations

from gymnasium import spaces
from stable_baselines3.common.policies import ContinuousCritic
from stable_baselines3.common.preprocessing import get_action_dim
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, create_mlp
from torch import nn


class LayerNormCritic(ContinuousCritic):
    """SB3's ``ContinuousCritic`` with a ``LayerNorm`` after each hidden ``Linear`` of each
    Q-network (SB3's ``create_mlp(..., post_linear_modules=[nn.LayerNorm])``).

    Takes ContinuousCritic's arguments. Its Linear layers are drawn in the same order as
    ContinuousCritic's (a LayerNorm starts at weight 1 and bias 0 and draws nothing), so the
    generator moves as it does for the plain critic.
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Box,
        net_arch: list[int],
        features_extractor: BaseFeaturesExtractor,
        features_dim: int,
        activation_fn: type[nn.Module] = nn.ReLU,
        normalize_images: bool = True,
        n_critics: int = 2,
        share_features_extractor: bool = True,
    ) -> None:
        # ContinuousCritic with no Q-network, then ours in its place (the same names qf0, ...).
        super().__init__(
            observation_space,
            action_space,
            net_arch,
            features_extractor,
            features_dim,
            activation_fn,
            normalize_images,
            n_critics=0,
            share_features_extractor=share_features_extractor,
        )
        self.n_critics = n_critics
        action_dim = get_action_dim(self.action_space)
        for idx in range(n_critics):
            layers = create_mlp(
                features_dim + action_dim,
                1,
                net_arch,
                activation_fn,
                post_linear_modules=[nn.LayerNorm],
            )
            q_net = nn.Sequential(*layers)
            self.add_module(f"qf{idx}", q_net)
            self.q_networks.append(q_net)
