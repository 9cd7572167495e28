# The tuned CADTC set (sb3_uav/hyperparams/tuned/cadtc.yaml) at the studies' budget of
# 2,000 episodes (its trial's noise decay, 843 episodes): the baseline of the levers of
# docs/results.md, "The gap to the planner, decomposed".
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
