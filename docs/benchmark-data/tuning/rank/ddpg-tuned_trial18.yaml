# ddpg-tuned trial 18 (rank 5 of 16 complete): validation return -154.42 at 2000 episodes; noise decay scaled x6 for 12000 episodes
learning_rate: 0.0007769445563970894
gamma: 0.923565094756974
batch_size: 256
tau: 0.004005419205419537
updates_per_episode: 2
action_noise:
  sigma: 0.2128803863068131
  decay_episodes: 5844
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
