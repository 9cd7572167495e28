# Search space of the td3 learner (data only: tuning/samplers.py reads it with yaml.safe_load).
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
learning_rate:
  float: {low: 1.0e-5, high: 3.0e-3, log: true}
  to: learning_rate
one_minus_gamma:
  float: {low: 0.005, high: 0.2, log: true}
  to: gamma
  transform: one_minus
log2_batch_size:
  int: {low: 6, high: 10}
  to: batch_size
  transform: exp2
tau:
  float: {low: 1.0e-3, high: 5.0e-2, log: true}
  to: tau
noise_type:
  categorical: [normal, ornstein_uhlenbeck]
  to: action_noise.type
noise_sigma:
  float: {low: 0.05, high: 0.5}
  to: action_noise.sigma
net_arch:
  categorical: [small, medium, large]
  to: policy_kwargs.net_arch
  values:
    small: {pi: [64, 64], qf: [64, 64]}
    medium: {pi: [128, 128, 64], qf: [128, 128, 64]}
    large: {pi: [256, 256, 128], qf: [256, 256, 128]}
# Batch-size updates per joint episode of every env copy: 1 is the authors' regime (the
# defaults' and the results'); SB3's gradient_steps would train in another regime.
updates_per_episode:
  categorical: [0.5, 1, 2]
  to: updates_per_episode
policy_delay:
  int: {low: 1, high: 3}
  to: policy_delay
target_policy_noise:
  float: {low: 0.05, high: 0.4}
  to: target_policy_noise
