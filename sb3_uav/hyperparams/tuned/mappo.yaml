# Tuned hyperparameters of mappo (data only; `sb3-uav train --algo mappo --hyperparams tuned`).
#
# Study: mappo-tuned2, Optuna TPE with median pruning (4 startup trials, 12,500 env steps of
# warm-up), one worker on a JournalStorage file; 24 trials (10 complete, 14 pruned), the MAPPO
# paper's defaults enqueued as trial 0. Each trial: 2,000 episodes (50,000 env steps) of 32
# env copies, lambda 0.5, difference rewards, training seed 0; score: the mean team-reward
# return on 50 validation layouts (evaluation seed 1, apart from the test layouts of
# docs/results.md). Best: trial 15, -150.78 (the defaults, trial 0: -217.98). As for IPPO
# (ippo.yaml), the good trials take 4 mini-batches of one-episode rollouts, 10-15 epochs and
# a learning rate of 1.2e-3 to 2.9e-3. The value function reads the global state
# (policy_kwargs.critic_observation: state), the actor its local observation.
# Trials CSV and plots: docs/benchmark-data/ppo/mappo/. At 12,000 episodes: docs/results.md
# ("IPPO and MAPPO").
# Reproduce: STAGES=study ALGOS=mappo TRIALS=24 bash experiments/ppo.sh
learning_rate: 0.0012181507679717637
n_steps: 25
minibatches: 4
n_epochs: 15
gamma: 0.8937309531881164
gae_lambda: 0.9865932408901811
clip_range: 0.1963202872156895
ent_coef: 0.001651596414862598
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
  critic_observation: state
  log_std_init: -0.15568787621142266
