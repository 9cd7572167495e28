# Presets of `sb3-uav benchmark --preset NAME` (data only: read with yaml.safe_load).
#
# Budgets are in ENV STEPS (joint steps of all N UAVs), equal for every learner; the engine
# converts them to SB3 timesteps: x N for the per-agent learners (cadtc, cadtc-nosc, ddpg,
# td3: one timestep per agent transition), x 1 for the centralized ones (maddpg, matd3: one
# timestep per joint transition). `learning_starts_env_steps` is converted the same way
# (null keeps each learner's default). `hyperparams` changes the learners' defaults
# (sb3_uav/hyperparams/defaults.yaml): `common` for all, then per learner.
#
# A preset file of your own (`--preset my.yaml`) holds one such mapping; `base: quick`
# starts it from a built-in preset and changes only the keys it gives.
#
# Without a file, flags override a preset's values: `--episodes N` (env_steps = N x the
# scenario's episode_length), `--seeds`, `--aoi-weights`, `--learners`, `--heuristics`,
# `--n-envs`; e.g. `--preset paper --episodes 2000 --seeds 0 1 --aoi-weights 0.5`. The
# resolved preset (OUT/preset.yaml) lists them under `overrides` (given value and the
# preset's own), and the budget line printed at the start says what was overridden.

quick:
  description: >-
    Small-budget smoke reproduction for a 2-core machine, in the regime that won the
    comparison of docs/results.md (the authors': 32 env copies, one batch-1024 update per
    joint episode, noise decaying over the first 800 episodes) with difference rewards:
    3 lambdas, 1 seed, 2,000 episodes per learner. From the per-episode CPU costs measured
    there (CADTC 73 ms, DDPG 16 ms, MADDPG 61 ms) the 18 learner runs need about 1,900
    CPU-seconds of training, some 16 minutes with --jobs 2 on an idle machine. The paper
    trains 50,000 episodes and the learners' curves flatten after about 5,000: expect noisy
    rankings.
  small_budget: true
  learners: [cadtc, cadtc-nosc, ddpg, td3, maddpg, matd3]
  heuristics: [random, greedy, auction]
  aoi_weights: [0.0, 0.5, 1.0]
  seeds: [0]
  env_steps: 50000
  n_envs: 32
  learning_starts_env_steps: 500
  # Held-out evaluation of every final model and heuristic: the same layouts for all.
  eval_episodes: 50
  eval_seed: 0
  # Learning-curve points (Fig. 3): an evaluation every this many env steps.
  curve_every_env_steps: 5000
  curve_episodes: 10
  curve_aoi_weight: 0.5
  # 0: no mid-run checkpoints (a crashed run restarts from scratch).
  checkpoint_every_env_steps: 0
  tensorboard: true
  scenario: {reward_mode: difference}
  hyperparams:
    common:
      action_noise: {type: normal, sigma: 0.3, decay_episodes: 800, final_scale: 0.0}

paper:
  description: >-
    The authors' budget and regime: 50,000 episodes x 25 steps (1.25 M env steps) per run,
    32 env copies stepped together, one batch-1024 update per joint episode, exploration
    noise decaying from 1 to 0 over the first 20,000 episodes (the learners' defaults), and
    each UAV trained on its difference reward (the evaluation always scores the team
    reward). lambda 0 to 1 in steps of 0.1, 3 seeds, CADTC, CADTC-noSC, DDPG and MADDPG.
    Finished runs are kept, so it can be stopped and resumed; `--aoi-weights 0.5` and
    `--seeds 0` shrink it (see `sb3-uav benchmark --help`).
  small_budget: false
  learners: [cadtc, cadtc-nosc, ddpg, maddpg]
  heuristics: [random, greedy, auction]
  aoi_weights: [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]
  seeds: [0, 1, 2]
  env_steps: 1250000
  n_envs: 32
  learning_starts_env_steps: null
  eval_episodes: 100
  eval_seed: 0
  curve_every_env_steps: 25000
  curve_episodes: 20
  curve_aoi_weight: 0.5
  checkpoint_every_env_steps: 125000
  tensorboard: true
  scenario: {reward_mode: difference}
  hyperparams: {}
