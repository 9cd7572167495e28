# The tuned IPPO set (sb3_uav/hyperparams/tuned/ippo.yaml) with the Deep Sets extractor
# (sb3_uav.cadtc.set_encoder) in place of the flat MLP input: the runs of
# docs/results.md, "The gap to the planner, decomposed", at observed_sensors 3 and K.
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
  features_extractor_class: sets
