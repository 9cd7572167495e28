name: cadtc50k
description: 'The authors'' budget and regime: 50,000 episodes x 25 steps (1.25 M
  env steps) per run, 32 env copies stepped together, one batch-1024 update per joint
  episode, exploration noise decaying from 1 to 0 over the first 20,000 episodes (the
  learners'' defaults), and each UAV trained on its difference reward (the evaluation
  always scores the team reward). lambda 0 to 1 in steps of 0.1, 3 seeds, CADTC, CADTC-noSC,
  DDPG and MADDPG. Finished runs are kept, so it can be stopped and resumed; `--aoi-weights
  0.5` and `--seeds 0` shrink it (see `sb3-uav benchmark --help`).'
small_budget: false
learners:
- cadtc
heuristics: []
aoi_weights:
- 0.5
seeds:
- 1
env_steps: 1250000
n_envs: 32
learning_starts_env_steps: null
eval_episodes: 100
eval_seed: 0
curve_every_env_steps: 50000
curve_episodes: 20
curve_aoi_weight: 0.5
checkpoint_every_env_steps: 100000
tensorboard: true
scenario:
  reward_mode: difference
hyperparams: {}
models: {}
overrides: {}
