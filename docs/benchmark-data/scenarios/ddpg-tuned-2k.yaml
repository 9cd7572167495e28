# The tuned DDPG of sb3_uav/hyperparams/tuned/ddpg.yaml (study ddpg-tuned, trial 35) at the
# study's own budget of 2,000 episodes: its noise decays over 858 of them, as in the trial
# (the shipped file scales the decay to 5,148 of 12,000). Used by experiments/one_change_learners.sh.
learning_rate: 0.0006728896938551628
gamma: 0.9265731761156277
batch_size: 256
tau: 0.004362646151805039
updates_per_episode: 2
action_noise:
  sigma: 0.26829125932553965
  decay_episodes: 858
policy_kwargs:
  net_arch:
    pi: [256, 256, 128]
    qf: [256, 256, 128]
