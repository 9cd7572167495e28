# The lever n-step returns: the 2,000-episode tuned CADTC (cadtc_tuned_2000.yaml) with
# SB3's 3-step returns (n_steps: 3, its NStepReplayBuffer).
learning_rate: 0.0018479171524836946
gamma: 0.8747390504373778
batch_size: 512
tau: 0.0018706126498016342
updates_per_episode: 2
action_noise:
  sigma: 0.3250728343270142
  decay_episodes: 843
policy_kwargs:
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
n_steps: 3
