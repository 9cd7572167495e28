# The paper's Algorithm 1 read literally: one gradient step per agent transition
# (train_freq 1 with gradient_steps -1 makes n_envs * N updates per vector step) and a
# constant Gaussian exploration noise. Use with `sb3-uav train --hyperparams` this file.
train_freq: 1
gradient_steps: -1
action_noise:
  type: normal
  sigma: 0.1
  decay_episodes: null
