# The shipped DDPG's hyperparameters (docs/benchmark-data/models/ddpg_lam0.5_seed0.yaml), with
# the exploration noise decayed over the same share of a 4,000-episode run (2/3) as over its
# 12,000 episodes.
learning_rate: 0.001
gamma: 0.96
tau: 0.01
batch_size: 1024
buffer_size: 100000
learning_starts: 2500
updates_per_episode: 1
action_noise:
  type: normal
  sigma: 0.3
  decay_episodes: 2700
  final_scale: 0.0
policy_kwargs:
  net_arch:
    pi: [128, 128, 64]
    qf: [128, 128, 64]
