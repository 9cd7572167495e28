# The lever 'more gradient steps per sample with a LayerNorm critic, with periodic resets'
# (issue 29.4): cadtc_2k_ln_utd8.yaml (the 2,000-episode tuned CADTC with 8 updates per joint
# episode and a LayerNorm critic) whose actor, critic, targets and optimizers are
# re-initialised every 500 joint episodes, the replay buffer kept (Nikishin et al. 2022).
learning_rate: 0.0018479171524836946
gamma: 0.8747390504373778
batch_size: 512
tau: 0.0018706126498016342
updates_per_episode: 8
action_noise:
  sigma: 0.3250728343270142
  decay_episodes: 843
policy_kwargs:
  critic_layer_norm: true
  net_arch:
    pi:
    - 256
    - 256
    - 128
    qf:
    - 256
    - 256
    - 128
  features_extractor_kwargs:
    encoder_arch:
    - 128
    - 128
    gru_hidden_size: 32
reset_every_episodes: 500
