# Search space of the tqc learner (data only: tuning/samplers.py reads it with yaml.safe_load).
#
# Each entry is one parameter Optuna samples, in the space where a tuner works best, and says
# where its value goes:
#   float: {low, high, log}  |  int: {low, high, step, log}  |  categorical: [choices]
#   to:        dotted path in the hyperparameters that `sb3-uav train --hyperparams` reads
#              (the SB3 constructor kwargs; see sb3_uav/hyperparams/defaults.yaml)
#   transform: one_minus (value -> 1 - value) | exp2 (value -> 2 ** value), optional
#   values:    for a categorical, the hyperparameter each choice stands for, optional
# A parameter whose target the study's fixed hyperparameters (`sb3-uav tune --hyperparams`)
# already set is not searched.
#
# The space lives in the authors' training regime (sb3_uav/hyperparams/defaults.yaml): updates
# are counted per joint episode (`updates_per_episode`, one SB3 train call each episode with
# one gradient step per env copy), never as SB3's `gradient_steps`, so every trial trains like
# the defaults and the results do. The Gaussian exploration noise keeps the defaults' shape
# (its scale falls linearly to 0) and the study searches its sigma and how many episodes it
# decays over. The defaults of a 2,000-episode trial sit inside every range (decay 1,333
# episodes: the results' 8,000 of 12,000 scaled to the trial), so a study can enqueue them.
learning_rate:
  float: {low: 1.0e-4, high: 3.0e-3, log: true}
  to: learning_rate
one_minus_gamma:
  float: {low: 0.02, high: 0.2, log: true}
  to: gamma
  transform: one_minus
log2_batch_size:
  int: {low: 8, high: 10}
  to: batch_size
  transform: exp2
tau:
  float: {low: 1.0e-3, high: 5.0e-2, log: true}
  to: tau
# Batch-size updates per joint episode of every env copy: 1 is the authors' regime.
updates_per_episode:
  categorical: [0.5, 1, 2]
  to: updates_per_episode
noise_sigma:
  float: {low: 0.1, high: 0.5}
  to: action_noise.sigma
# Joint episodes over which the noise scale falls from 1 to 0, for a trial's budget: scale it
# with the budget when training longer (sb3_uav/hyperparams/tuned/ does).
noise_decay_episodes:
  int: {low: 500, high: 2000}
  to: action_noise.decay_episodes
net_arch:
  categorical: [small, medium, large]
  to: policy_kwargs.net_arch
  values:
    small: {pi: [64, 64], qf: [64, 64]}
    medium: {pi: [128, 128, 64], qf: [128, 128, 64]}
    large: {pi: [256, 256, 128], qf: [256, 256, 128]}
