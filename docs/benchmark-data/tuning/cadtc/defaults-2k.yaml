# The learner's defaults (sb3_uav/hyperparams/defaults.yaml) as the search space's parameters,
# for a 2,000-episode trial: the results' noise decay of 8,000 of 12,000 episodes scaled to
# 1,333 of 2,000. `sb3-uav tune --enqueue` runs them as the study's first trial.
learning_rate: 1.0e-3
one_minus_gamma: 0.04
log2_batch_size: 10
tau: 0.01
updates_per_episode: 1
noise_sigma: 0.3
noise_decay_episodes: 1333
net_arch: medium
message_size: 128
gru_hidden_size: 64
