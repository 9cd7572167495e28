# ddpg-tuned trial 23 (rank 3 of 16 complete): validation return -152.56 at 2000 episodes; noise decay scaled x6 for 12000 episodes
learning_rate: 0.0013102373200490484
gamma: 0.8949084151481498
batch_size: 256
tau: 0.0032718726555994917
updates_per_episode: 2
action_noise:
  sigma: 0.2226242293629267
  decay_episodes: 4656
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
