# The IPPO/MAPPO defaults (sb3_uav/hyperparams/defaults.yaml) in the search space's parameters
# (tuning/spaces/ippo.yaml, mappo.yaml), enqueued as each study's trial 0 (`tune --enqueue`).
learning_rate: 7.0e-4
one_minus_gamma: 0.01
gae_lambda: 0.95
n_steps: 50
n_epochs: 10
clip_range: 0.2
ent_coef: 0.01
net_arch: small
minibatches: 1
log_std_init: 0.0
