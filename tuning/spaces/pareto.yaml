# Scenario parameters searched by a multi-objective study (`sb3-uav tune --objective pareto`),
# in the format of the learner spaces beside this file. `scenario.` paths change the scenario
# (sb3_uav.envs.UAVAoIConfig) rather than the hyperparameters: a Pareto study searches the reward's
# AoI weight lambda with the hyperparameters and ranks trials by mean AoI and mean energy.
aoi_weight:
  float: {low: 0.0, high: 1.0}
  to: scenario.aoi_weight
