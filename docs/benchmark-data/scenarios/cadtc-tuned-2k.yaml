# The tuned CADTC of sb3_uav/hyperparams/tuned/cadtc.yaml (study cadtc-tuned, trial 33) at the
# study's own budget of 2,000 episodes: its noise decays over 843 of them, as in the trial
# (the shipped file scales the decay to 5,058 of 12,000). Used by experiments/one_change_learners.sh.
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
    pi: [256, 256, 128]
    qf: [256, 256, 128]
  features_extractor_kwargs:
    encoder_arch: [128, 128]
    gru_hidden_size: 32
