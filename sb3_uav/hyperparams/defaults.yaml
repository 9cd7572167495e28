# Default hyperparameters of every learner (data only: read with yaml.safe_load).
#
# Source: the CADTC authors' published settings (see docs/algorithms.md). Their README and
# their config file disagree on gamma (0.95 / 0.96) and tau (0.001 / 0.01); we follow the
# config file, the values their code actually ran with.
#
# Training regime: the one the authors' code runs (their `steps_per_update: 25`, 50,000
# episodes): one batch-1024 update per joint episode (`updates_per_episode: 1`: one SB3 train
# call every episode_length vector steps with one gradient step per env copy), and an
# exploration noise whose scale falls linearly from 1 to 0 over the first 20,000 joint
# episodes. The paper's Algorithm 1 read literally (one update per agent transition, constant
# noise) is sb3_uav/hyperparams/regimes/paper-literal.yaml (`--hyperparams` it).
#
# learning_starts and buffer_size count transitions (agent slots), as SB3 does.
common: &common
  learning_rate: 1.0e-3
  gamma: 0.96
  tau: 0.01
  batch_size: 1024
  buffer_size: 100000
  learning_starts: 2500
  updates_per_episode: 1
  action_noise:
    type: normal
    sigma: 0.3
    decay_episodes: 20000
    final_scale: 0.0

cadtc:
  <<: *common
  policy_kwargs:
    net_arch: {pi: [128, 128, 64], qf: [128, 128, 64]}
    features_extractor_kwargs: {encoder_arch: [128, 128], gru_hidden_size: 64}

cadtc-nosc:
  <<: *common
  policy_kwargs:
    net_arch: {pi: [128, 128, 64], qf: [128, 128, 64]}
    features_extractor_kwargs: {encoder_arch: [128, 128], gru_hidden_size: 64}

ddpg:
  <<: *common
  policy_kwargs:
    net_arch: {pi: [128, 128, 64], qf: [128, 128, 64]}

td3:
  <<: *common
  policy_kwargs:
    net_arch: {pi: [128, 128, 64], qf: [128, 128, 64]}

# MADDPG / MATD3 on the centralized env: one SB3 timestep is one *joint* transition (all N
# UAVs), so buffer_size and learning_starts count env steps here; one update is one joint
# update (every agent's actor and critic loss at once).
maddpg:
  <<: *common
  policy_kwargs:
    net_arch: {pi: [128, 128, 64], qf: [128, 128, 64]}

# MATD3's flags (twin critics, policy_delay 2, target smoothing 0.2 / clip 0.5) are the MATD3
# class defaults, SB3's TD3 values.
matd3:
  <<: *common
  policy_kwargs:
    net_arch: {pi: [128, 128, 64], qf: [128, 128, 64]}
