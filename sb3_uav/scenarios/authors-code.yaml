# The scenario the authors' public code runs (their MPE-based scenario file, config dict and
# reward; "their code" below), where it differs from the paper's text. Everything it does
# not set, or that has no effect in it, keeps the paper's value (paper IV) or this
# project's choice, as said per line. docs/environment.md compares it with paper.yaml field
# by field and lists what of their code is left out, and why (e.g. their energy speed
# ignores the y component: here both components count).
#
# Not part of a scenario: aoi_weight (lambda; their code sweeps it over 0..1; --aoi-weight,
# default 0.5) and reward_mode (--set).
# Data only: read with yaml.safe_load by sb3_uav.scenarios.scenario_values.
area_size_m: 100.0           # their code: positions uniform in [-range, range], range = 50 m
num_uavs: 5                  # their code: UAV_n = 5 (as paper IV)
num_sensors: 10              # their code: UE_n = 10 (as paper IV)
altitude_m: 50.0             # their code: height = 50 m
comm_radius_m: 10.0          # their code: d_max = 10 m (their link-budget radius is larger)
max_speed_mps: 40.0          # not in their scenario file: paper IV
rotor_tip_speed_mps: 200.0   # their code: U_tip^2 = 200 * 200 (as paper IV)
blade_power_w: 580.0         # their code: delta/8 rho s A (omega R)^3 = 580.6 W (paper IV: 580)
slot_s: 1.0                  # paper IV
bandwidth_hz: 1.0e+6         # unused by the instant uplink: our choice, as paper.yaml
data_size_bits: 2.0e+7       # unused by the instant uplink: our choice, as paper.yaml
tx_power_mw: 500.0           # unused by the instant uplink: paper IV
noise_power_dbm: -100.0      # unused by the instant uplink: paper IV
path_loss_exponent: 2.0      # unused by the instant uplink: their code alpha = -2 (d^alpha)
los_loss_db: -3.0            # unused by the instant uplink: their code -3 dB (as paper IV)
nlos_loss_db: -23.0          # unused by the instant uplink: their code -23 dB (as paper IV)
los_a: 5.0                   # their code: p_los_C = 5 (unused by the instant uplink)
los_b: 0.35                  # their code: p_los_B = 0.35 (unused by the instant uplink)
collision_distance_m: 6.0    # their code: agents of size 3 collide below 3 + 3 m
collision_penalty: 0.5       # their code: -1/2 per ordered colliding pair = 1 per pair
wind_std_mps: 0.0            # their code: no random motion term (MPE's u_noise unset)
episode_length: 25           # their code: T_max = 25
observed_sensors: 3          # their code: idx_nearby[:N_neighbor + 1], N_neighbor = 2
observed_uavs: 2             # their code: A_neighbor + 1 nearest agents, the UAV itself among them
uplink: instant              # their code: a covered SN's AoI resets to 1 at once, no TDMA
energy_normalisation: min-max  # their code: (P - P_min) / (P_max - P_min), in [0, 1]
energy_weight: 10.0          # their code: (1 - lambda) * 10 * mean power
energy_over_uavs: mean       # their code: np.mean over the UAVs
