# The lever 'more gradient steps per sample with a LayerNorm critic' (issue 29.4): the
# 2,000-episode tuned CADTC (docs/benchmark-data/gap/cadtc_tuned_2000.yaml) with 8 updates per joint
# episode instead of 2 and a LayerNorm after each hidden layer of the critic.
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
