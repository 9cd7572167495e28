# Fig. 4 (docs/results.md, "Fig. 4"), the resolved preset the benchmark wrote. First train the
# tuned DDPG and the CADTC warm start at each lambda and seed (the commands in docs/results.md),
# then rerun: sb3-uav benchmark --preset docs/benchmark-data/fig4/preset.yaml --out fig4;
# redraw: --replot --out docs/benchmark-data/fig4
name: fig4
description: 'Fig. 4: the heuristics, the planner, the tuned DDPG (trained by sb3-uav
  train, chosen on validation layouts) and the CADTC warm start (the imitation preset''s
  final models) at lambda 0, 0.25, 0.5, 0.75, 1 on the paper setting, 3 seeds, 100
  held-out layouts'
small_budget: false
learners: []
heuristics:
- random
- greedy
- auction
- auction-joint
- planner
aoi_weights:
- 0.0
- 0.25
- 0.5
- 0.75
- 1.0
seeds:
- 0
- 1
- 2
env_steps: 50000
n_envs: 32
learning_starts_env_steps: 500
eval_episodes: 100
eval_seed: 0
curve_every_env_steps: 5000
curve_episodes: 10
curve_aoi_weight: 0.5
checkpoint_every_env_steps: 0
tensorboard: true
scenario:
  reward_mode: difference
hyperparams:
  common:
    action_noise:
      type: normal
      sigma: 0.3
      decay_episodes: 800
      final_scale: 0.0
models:
  ddpg-tuned: runs/fig4-learners/ddpg_lam{aoi_weight}_seed{seed}_best.zip
  cadtc-warm: runs/fig4-learners/cadtc-warm_lam{aoi_weight}_seed{seed}.zip
overrides: {}
