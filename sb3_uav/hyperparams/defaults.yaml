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

# sb3-contrib's TQC (Kuznetsov et al. 2020) on the local view: DDPG's regime and networks,
# TQC's own 2 critics of 25 quantiles (2 of each net's top quantiles dropped) and its learned
# entropy weight; the scheduled Gaussian noise of the others adds to its stochastic actor.
tqc:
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

# IPPO / MAPPO: SB3's PPO with parameter sharing, the settings of the MAPPO paper (Yu et al.,
# "The Surprising Effectiveness of PPO in Cooperative Multi-Agent Games", its MPE tables):
# learning rate 7e-4, 10 PPO epochs over one mini-batch (the whole rollout), clip 0.2,
# GAE lambda 0.95, gamma 0.99, entropy 0.01, value-loss weight 1, gradient norm 10, a
# 64-64 ReLU MLP. A rollout is 2 episodes of every slot (n_steps 50: 50 x 32 copies x 5 UAVs
# = 8,000 transitions); `minibatches` (ours) splits it, 1: one batch of the whole rollout,
# whatever the number of copies (SB3's batch_size follows). MAPPO's value function also reads
# the global state (policy_kwargs.critic_observation: state; sb3_uav.mappo), its actor not.
ippo: &ppo
  learning_rate: 7.0e-4
  n_steps: 50
  minibatches: 1
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.01
  vf_coef: 1.0
  max_grad_norm: 10.0
  policy_kwargs:
    net_arch: {pi: [64, 64], vf: [64, 64]}
    activation_fn: relu

mappo:
  <<: *ppo
  policy_kwargs:
    net_arch: {pi: [64, 64], vf: [64, 64]}
    activation_fn: relu
    critic_observation: state

# The same PPO learners in the target action space (sb3_uav.vec_env.TargetActions: an observed
# SN or hover and a speed per UAV), with IPPO's / MAPPO's settings; cadtc-ppo-targets reads the
# joint view through CADTC's message encoder and bi-GRU (CADTCActorCriticPolicy) with the
# authors' encoder sizes.
ippo-targets:
  <<: *ppo

mappo-targets:
  <<: *ppo
  policy_kwargs:
    net_arch: {pi: [64, 64], vf: [64, 64]}
    activation_fn: relu
    critic_observation: state

cadtc-ppo-targets:
  <<: *ppo
  policy_kwargs:
    net_arch: {pi: [64, 64], vf: [64, 64]}
    activation_fn: relu
    features_extractor_kwargs:
      encoder_arch: [128, 128]
      gru_hidden_size: 64
