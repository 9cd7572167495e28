# Tuned hyperparameters of ddpg (data only; `sb3-uav train --algo ddpg --hyperparams tuned`).
#
# Study: ddpg-tuned, Optuna TPE (multivariate, constant liar) with median pruning, two worker
# processes on one JournalStorage file; 41 trials (16 complete, 25 pruned), the defaults
# enqueued as trial 0. Each trial: 2,000 episodes (50,000 env steps) of 32 env copies in the
# authors' regime (updates per joint episode), lambda 0.5, difference rewards, training seed 0;
# score: the mean team-reward return on 50 validation layouts (evaluation seed 1, apart from the
# test layouts of docs/results.md). Best: trial 35, -151.19 (the defaults, trial 0: -157.51).
# Its noise decay, 858 of 2,000 episodes, is scaled to 5,148 for the 12,000-episode budget the
# results train (the same fraction of training). Tuned against the defaults at 12,000
# episodes, 3 seeds: docs/results.md ("Tuned hyperparameters").
# Reproduce: bash experiments/tuning_studies.sh   (STAGES=ddpg: the study;
#   retrain-ddpg: this file's runs)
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
