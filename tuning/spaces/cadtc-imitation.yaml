# Search space of the warm-start recipe's imitation parameters for cadtc (data only, the format
# of cadtc.yaml beside this file; use it with `sb3-uav tune --algo cadtc --space
# tuning/spaces/cadtc-imitation.yaml`, and give the recipe's other settings, e.g.
# docs/benchmark-data/imitation/preset.yaml's cadtc section, with --hyperparams).
#
# It searches how the actor is cloned (the teacher, the recorded episodes, the noise the
# recording adds, the fit's updates and step size, DAgger rounds) and how TD learning keeps
# the cloning term (TD3+BC's alpha, the critic warm-up). The planner, which sees the whole
# state, can stay in the objective only through the frozen clone (bc_reference: clone), so the
# teacher's choices carry their reference with them. The recipe of docs/results.md
# ("Warm start by imitation") sits inside every range, so a study can enqueue it.
teacher:
  categorical: [auction-joint, planner]
  to: imitation
  values:
    auction-joint: {teacher: auction-joint, bc_reference: teacher}
    planner: {teacher: planner, bc_reference: clone}
imitation_episodes:
  categorical: [128, 384, 1024]
  to: imitation.episodes
exploration_sigma:
  float: {low: 0.0, high: 0.5}
  to: imitation.exploration_sigma
imitation_gradient_steps:
  int: {low: 1000, high: 6000, step: 500}
  to: imitation.gradient_steps
imitation_learning_rate:
  float: {low: 3.0e-4, high: 3.0e-3, log: true}
  to: imitation.learning_rate
dagger_rounds:
  int: {low: 0, high: 3}
  to: imitation.dagger_rounds
bc_alpha:
  float: {low: 0.5, high: 20.0, log: true}
  to: imitation.bc_alpha
critic_warmup_episodes:
  categorical: [0, 256, 1024]
  to: imitation.critic_warmup_episodes
