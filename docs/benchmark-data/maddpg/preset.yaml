name: maddpg12k
description: 'MADDPG at lambda 0.5, 12,000 episodes, seeds 1 and 2 (seed 0 is in docs/benchmark-data/extras/),
  noise decay over 8,000: the extras preset for MADDPG only'
small_budget: false
learners:
- maddpg
heuristics: []
aoi_weights:
- 0.5
seeds:
- 1
- 2
env_steps: 300000
n_envs: 32
learning_starts_env_steps: null
eval_episodes: 100
eval_seed: 0
curve_every_env_steps: 25000
curve_episodes: 20
curve_aoi_weight: 0.5
checkpoint_every_env_steps: 50000
tensorboard: true
scenario:
  reward_mode: difference
hyperparams:
  common:
    action_noise:
      type: normal
      sigma: 0.3
      decay_episodes: 8000
      final_scale: 0.0
overrides: {}
