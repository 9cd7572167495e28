name: paper50k
description: the paper's budget (50,000 episodes, authors' regime, noise decay over
  20,000) at lambda 0.5, 3 seeds of CADTC and DDPG (seed 0 from the session of 2026-12-16,
  seeds 1 and 2 from that of 2026-12-20; runs of cadtc50k/ and ddpg50k/), auction
  and greedy
small_budget: false
learners:
- cadtc
- ddpg
heuristics:
- auction
- greedy
aoi_weights:
- 0.5
seeds:
- 0
- 1
- 2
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
overrides: {}
