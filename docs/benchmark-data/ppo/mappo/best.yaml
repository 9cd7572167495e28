# sb3-uav tune: study 'mappo-tuned2', trial 15: mean held-out return -150.784
# over seeds [0], 50000 env steps each. Train with:
#   sb3-uav train --algo mappo --aoi-weight 0.5 --set reward_mode=difference --env-steps 50000 --n-envs 32 --hyperparams mappo-best.yaml --out models/mappo-tuned2-trial15
learning_rate: 0.0012181507679717637
n_steps: 25
minibatches: 4
n_epochs: 15
gamma: 0.8937309531881164
gae_lambda: 0.9865932408901811
clip_range: 0.1963202872156895
ent_coef: 0.001651596414862598
vf_coef: 1.0
max_grad_norm: 10.0
policy_kwargs:
  net_arch:
    pi:
    - 128
    - 128
    vf:
    - 128
    - 128
  activation_fn: relu
  critic_observation: state
  log_std_init: -0.15568787621142266
