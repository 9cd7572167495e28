# The paper's scenario: Chen, Liu, Zhang, Hanzo, "Learning-Aided UAV-Cooperation Reduces the
# Age-of-Information in Wireless Networks", section IV (paper IV below), with this project's
# documented choices where the paper gives no value (docs/environment.md, "The values the
# paper does not give"). It equals UAVAoIConfig(): `--config paper` changes nothing.
#
# Not part of a scenario: aoi_weight (lambda; --aoi-weight, the benchmark's grid; default
# 0.5, the paper's Fig. 3) and reward_mode (what a learner is trained on; --set).
# Data only: read with yaml.safe_load by sb3_uav.scenarios.scenario_values.
area_size_m: 200.0           # paper IV: 200 m x 200 m
num_uavs: 5                  # paper IV
num_sensors: 10              # paper IV
altitude_m: 100.0            # paper IV
comm_radius_m: 20.0          # paper IV: D_max, horizontal
max_speed_mps: 40.0          # paper IV: V_max
rotor_tip_speed_mps: 200.0   # paper IV: U_tip
blade_power_w: 580.0         # paper IV: P0
slot_s: 1.0                  # paper IV: delta
bandwidth_hz: 1.0e+6         # not in the paper; our choice (~28 Mbit/s to a lone SN)
data_size_bits: 2.0e+7       # not in the paper; our choice (a lone SN finishes in one slot)
tx_power_mw: 500.0           # paper IV
noise_power_dbm: -100.0      # paper IV
path_loss_exponent: 2.0      # paper IV: alpha
los_loss_db: -3.0            # paper IV: mu_LoS
nlos_loss_db: -23.0          # paper IV: mu_NLoS
los_a: 9.61                  # not in the paper; Al-Hourani's urban sigmoid
los_b: 0.16                  # not in the paper; Al-Hourani's urban sigmoid
collision_distance_m: 5.0    # not in the paper; our choice (rotor span plus GPS error)
collision_penalty: 1.0       # paper III-A: "set to one", per colliding UAV
wind_std_mps: 1.0            # not in the paper (w unspecified); our choice, a light gust
episode_length: 25           # authors' README: T = 25 slots
observed_sensors: 2          # paper IV: M_d^SN
observed_uavs: 2             # paper IV: M_d^UAV
uplink: tdma                 # paper II-C: eq. (1) TDMA and eq. (2) partial transmission
energy_normalisation: max    # paper eq. (3): C_n / C_max, in [C_min / C_max, 1]
energy_weight: 1.0           # paper eq. (3)
energy_over_uavs: sum        # paper eq. (3): sum over the UAVs
