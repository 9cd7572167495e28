# Search space of the ippo-targets learner (data only: tuning/samplers.py reads it with yaml.safe_load;
# the format is described in ddpg.yaml). Around the MAPPO paper's settings, the defaults
# (sb3_uav/hyperparams/defaults.yaml), which sit inside every range so a study can enqueue them.
# IPPO's space less the Gaussian's log-std: target actions are categorical (sb3_uav.vec_env.TargetActions).
learning_rate:
  float: {low: 1.0e-4, high: 3.0e-3, log: true}
  to: learning_rate
one_minus_gamma:
  float: {low: 0.005, high: 0.2, log: true}
  to: gamma
  transform: one_minus
gae_lambda:
  float: {low: 0.8, high: 0.99}
  to: gae_lambda
# Rollout length per slot in env steps (25 = one episode); the batch is the whole rollout.
n_steps:
  categorical: [25, 50, 100]
  to: n_steps
n_epochs:
  int: {low: 3, high: 15}
  to: n_epochs
clip_range:
  float: {low: 0.1, high: 0.3}
  to: clip_range
ent_coef:
  float: {low: 1.0e-4, high: 0.05, log: true}
  to: ent_coef
net_arch:
  categorical: [small, medium, large]
  to: policy_kwargs.net_arch
  values:
    small: {pi: [64, 64], vf: [64, 64]}
    medium: {pi: [128, 128], vf: [128, 128]}
    large: {pi: [256, 256], vf: [256, 256]}
# Mini-batches per rollout (ours: batch_size = the rollout / minibatches): with one, a 2,000-
# episode trial makes only about 300 gradient steps.
minibatches:
  categorical: [1, 2, 4, 8]
  to: minibatches
