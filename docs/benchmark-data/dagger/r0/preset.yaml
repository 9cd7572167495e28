name: cadtc_planner_dagger0
description: CADTC warm-started from the planner oracle on its own joint observation
  (behaviour cloning), then the TD3+BC phase of cadtc_td3bc with the frozen clone
  as the cloning term's reference; lambda 0.5, 3 seeds
small_budget: false
learners:
- cadtc
heuristics: []
aoi_weights:
- 0.5
seeds:
- 0
- 1
- 2
env_steps: 76800
n_envs: 32
learning_starts_env_steps: 0
eval_episodes: 100
eval_seed: 0
curve_every_env_steps: 12800
curve_episodes: 20
curve_aoi_weight: 0.5
checkpoint_every_env_steps: 25600
tensorboard: true
scenario:
  reward_mode: difference
hyperparams:
  cadtc:
    action_noise:
      type: normal
      sigma: 0.1
      decay_episodes: 3072
      final_scale: 0.0
    imitation:
      teacher: planner
      episodes: 384
      gradient_steps: 3000
      bc_alpha: 2.5
      critic_warmup_episodes: 1024
      dagger_rounds: 0
      bc_reference: clone
overrides: {}
