name: ddpg_td3bc
description: 'DDPG warm-started by behaviour cloning of auction-local (the auction
  each UAV runs alone on its own local observation, the teacher DDPG''s input allows),
  then 3,072 episodes of TD learning that keeps the cloning term (TD3+BC, alpha 2.5)
  after a 1,024-episode critic warm-up; lambda 0.5, 3 seeds: the CADTC recipe of docs/results.md
  for DDPG'
small_budget: false
learners:
- ddpg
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
  ddpg:
    action_noise:
      type: normal
      sigma: 0.1
      decay_episodes: 3072
      final_scale: 0.0
    imitation:
      teacher: auction-local
      episodes: 384
      gradient_steps: 3000
      bc_alpha: 2.5
      critic_warmup_episodes: 1024
overrides: {}
