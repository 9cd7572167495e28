# ddpg-tuned trial 38 (rank 2 of 16 complete): validation return -152.17 at 2000 episodes; noise decay scaled x6 for 12000 episodes
learning_rate: 0.0010510053593469383
gamma: 0.9260396207567156
batch_size: 256
tau: 0.006070854442113322
updates_per_episode: 2
action_noise:
  sigma: 0.29363169863912086
  decay_episodes: 5256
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
