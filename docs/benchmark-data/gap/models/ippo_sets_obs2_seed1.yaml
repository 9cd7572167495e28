algo: ippo
seed: 1
env_steps: 300000
timesteps: 1500000
n_envs: 32
device: cpu
checkpoint_freq: 10000
eval_freq: 25000
eval_episodes: 50
tensorboard_log: null
hyperparams:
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
scenario:
  area_size_m: 200.0
  num_uavs: 5
  num_sensors: 10
  altitude_m: 100.0
  comm_radius_m: 20.0
  max_speed_mps: 40.0
  rotor_tip_speed_mps: 200.0
  blade_power_w: 580.0
  slot_s: 1.0
  bandwidth_hz: 1000000.0
  data_size_bits: 20000000.0
  tx_power_mw: 500.0
  noise_power_dbm: -100.0
  path_loss_exponent: 2.0
  los_loss_db: -3.0
  nlos_loss_db: -23.0
  los_a: 9.61
  los_b: 0.16
  aoi_weight: 0.5
  collision_distance_m: 5.0
  collision_penalty: 1.0
  wind_std_mps: 1.0
  episode_length: 25
  observed_sensors: 2
  observed_uavs: 2
  reward_mode: difference
  uplink: tdma
  energy_normalisation: max
  energy_weight: 1.0
  energy_over_uavs: sum
eval_seed: 1
run_id: aa70cc1ef80c
