# ddpg-tuned trial 35 (rank 1 of 16 complete): validation return -151.19 at 2000 episodes; noise decay scaled x6 for 12000 episodes
learning_rate: 0.0006728896938551628
gamma: 0.9265731761156277
batch_size: 256
tau: 0.004362646151805039
updates_per_episode: 2
action_noise:
  sigma: 0.26829125932553965
  decay_episodes: 5148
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
