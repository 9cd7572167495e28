# Tuned hyperparameters of cadtc (data only; `sb3-uav train --algo cadtc --hyperparams tuned`).
#
# Study: cadtc-tuned, Optuna TPE (multivariate, constant liar) with median pruning, two worker
# processes on one JournalStorage file; 41 trials (16 complete, 25 pruned), the defaults
# enqueued as trial 0. Each trial: 2,000 episodes (50,000 env steps) of 32 env copies in the
# authors' regime (updates per joint episode), lambda 0.5, difference rewards, training seed 0;
# score: the mean team-reward return on 50 validation layouts (evaluation seed 1, apart from the
# test layouts of docs/results.md). Best: trial 33, -149.03 (the defaults, trial 0: -156.29).
# Its noise decay, 843 of 2,000 episodes, is scaled to 5,058 for the 12,000-episode budget the
# results train (the same fraction of training). Tuned against the defaults at 12,000
# episodes, 3 seeds: docs/results.md ("Tuned hyperparameters").
# Reproduce: bash experiments/tuning_studies.sh   (STAGES=cadtc: the study;
#   retrain-cadtc: this file's runs)
learning_rate: 0.0018479171524836946
gamma: 0.8747390504373778
batch_size: 512
tau: 0.0018706126498016342
updates_per_episode: 2
action_noise:
  sigma: 0.3250728343270142
  decay_episodes: 5058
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
  features_extractor_kwargs:
    encoder_arch:
    - 128
    - 128
    gru_hidden_size: 32
