# ddpg-tuned trial 34 (rank 4 of 16 complete): validation return -153.00 at 2000 episodes; noise decay scaled x6 for 12000 episodes
learning_rate: 0.0006540123364295768
gamma: 0.9512976955639028
batch_size: 256
tau: 0.005981262548064878
updates_per_episode: 2
action_noise:
  sigma: 0.2701256254637812
  decay_episodes: 5238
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
