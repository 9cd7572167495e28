# sb3-uav tune: study 'ippo-sets-K', trial 14: mean held-out return -172.034
# over seeds [0], 50000 env steps each. Train with:
#   sb3-uav train --algo ippo --aoi-weight 0.5 --set observed_sensors=10 --set observed_uavs=4 --set reward_mode=difference --env-steps 50000 --n-envs 32 --hyperparams docs/benchmark-data/gap/ippo_sets_K_tuned.yaml --out models/ippo-sets-K-trial14
# (docs/results.md, "The gap to the planner, decomposed", trains it at 12,000 episodes: --env-steps 300000)
learning_rate: 0.0004505338036750186
n_steps: 25
minibatches: 8
n_epochs: 7
gamma: 0.8391630055505968
gae_lambda: 0.8869139743882163
clip_range: 0.21317652209656665
ent_coef: 0.012536757140662673
vf_coef: 1.0
max_grad_norm: 10.0
policy_kwargs:
  net_arch:
    pi:
    - 256
    - 256
    vf:
    - 256
    - 256
  activation_fn: relu
  log_std_init: -1.4407981000654557
  features_extractor_class: sets
