# Tuned hyperparameters of ippo (data only; `sb3-uav train --algo ippo --hyperparams tuned`).
#
# Study: ippo-tuned2, Optuna TPE with median pruning (4 startup trials, 12,500 env steps of
# warm-up), one worker on a JournalStorage file; 24 trials (11 complete, 13 pruned), the MAPPO
# paper's defaults enqueued as trial 0. Each trial: 2,000 episodes (50,000 env steps) of 32
# env copies, lambda 0.5, difference rewards, training seed 0; score: the mean team-reward
# return on 50 validation layouts (evaluation seed 1, apart from the test layouts of
# docs/results.md). Best: trial 18, -151.41 (the defaults, trial 0: -207.19). The space
# (tuning/spaces/ippo.yaml) adds minibatches and log_std_init to the MAPPO paper's knobs; the
# good trials take 4 mini-batches of one-episode rollouts, 11-14 epochs and a learning rate
# of 1.5e-3 to 2.9e-3: about ten times the defaults' gradient steps per env step.
# Trials CSV and plots: docs/benchmark-data/ppo/ippo/. At 12,000 episodes: docs/results.md
# ("IPPO and MAPPO").
# Reproduce: STAGES=study ALGOS=ippo TRIALS=24 bash experiments/ppo.sh
learning_rate: 0.002495911694126959
n_steps: 25
minibatches: 4
n_epochs: 13
gamma: 0.9613649417527388
gae_lambda: 0.9483910466464696
clip_range: 0.10470651870047193
ent_coef: 0.004075185476545919
vf_coef: 1.0
max_grad_norm: 10.0
policy_kwargs:
  net_arch:
    pi:
    - 128
    - 128
    vf:
    - 128
    - 128
  activation_fn: relu
  log_std_init: -0.3938333326190189
