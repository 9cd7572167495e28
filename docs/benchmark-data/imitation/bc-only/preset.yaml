name: cadtc_bc
description: CADTC warm-started by behaviour cloning of the decentralized auction
  on its own joint observation (auction-joint), then no TD updates (learning starts
  after the one episode of the budget), lambda 0.5, 3 seeds
small_budget: false
learners:
- cadtc
heuristics:
- auction
- auction-joint
aoi_weights:
- 0.5
seeds:
- 0
env_steps: 800
n_envs: 32
learning_starts_env_steps: 1000
eval_episodes: 100
eval_seed: 0
curve_every_env_steps: 800
curve_episodes: 20
curve_aoi_weight: 0.5
checkpoint_every_env_steps: 0
tensorboard: true
scenario:
  reward_mode: difference
hyperparams:
  cadtc:
    imitation:
      teacher: auction-joint
      episodes: 384
      gradient_steps: 3000
overrides:
  seeds:
    value:
    - 0
    preset:
    - 0
    - 1
    - 2
