name: cadtc_td3bc
description: CADTC warm-started by behaviour cloning of auction-joint, then 3,072
  episodes of TD learning that keeps the cloning term (TD3+BC, alpha 2.5) after a
  1,024-episode critic warm-up; lambda 0.5, 3 seeds
small_budget: false
learners:
- cadtc
heuristics: []
aoi_weights:
- 0.0
- 0.25
- 0.75
- 1.0
seeds:
- 0
env_steps: 76800
n_envs: 32
learning_starts_env_steps: 0
eval_episodes: 100
eval_seed: 0
curve_every_env_steps: 12800
curve_episodes: 20
curve_aoi_weight: 0.25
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
      teacher: auction-joint
      episodes: 384
      gradient_steps: 3000
      bc_alpha: 2.5
      critic_warmup_episodes: 1024
overrides:
  seeds:
    value:
    - 0
    preset:
    - 0
    - 1
    - 2
  aoi_weights:
    value:
    - 0.0
    - 0.25
    - 0.75
    - 1.0
    preset:
    - 0.5
  curve_aoi_weight:
    value: 0.25
    preset: 0.5
