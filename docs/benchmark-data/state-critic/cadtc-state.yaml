# The tuned CADTC hyperparameters (sb3_uav/hyperparams/tuned/cadtc.yaml) with a critic that
# sees the full state (policy_kwargs.critic_observation: state; docs/algorithms.md). Data only.
# Trained by: the train commands of docs/results.md ("A critic that sees the full state").
learning_rate: 0.0018479171524836946
gamma: 0.8747390504373778
batch_size: 512
tau: 0.0018706126498016342
updates_per_episode: 2
action_noise:
  sigma: 0.3250728343270142
  decay_episodes: 5058
policy_kwargs:
  critic_observation: state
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
