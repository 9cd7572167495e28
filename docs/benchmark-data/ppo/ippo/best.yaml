# sb3-uav tune: study 'ippo-tuned2', trial 18: mean held-out return -151.407
# over seeds [0], 50000 env steps each. Train with:
#   sb3-uav train --algo ippo --aoi-weight 0.5 --set reward_mode=difference --env-steps 50000 --n-envs 32 --hyperparams ippo-best.yaml --out models/ippo-tuned2-trial18
learning_rate: 0.002495911694126959
n_steps: 25
minibatches: 4
n_epochs: 13
gamma: 0.9613649417527388
gae_lambda: 0.9483910466464696
clip_range: 0.10470651870047193
ent_coef: 0.004075185476545919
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
  log_std_init: -0.3938333326190189
