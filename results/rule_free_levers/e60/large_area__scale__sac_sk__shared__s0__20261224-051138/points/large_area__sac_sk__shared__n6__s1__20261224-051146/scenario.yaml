name: large_area
seed: 7
physics:
  altitude_m: 5.0
  slot_s: 1.0
  horizon_slots: 30
  max_speed_mps: 30.0
  carrier_hz: 2400000000.0
  los_a: 4.88
  los_b: 0.43
  eta_los_db: 0.1
  eta_nlos_db: 21.0
  beamwidth_rad: 0.5235987755982988
  antenna_gain_constant: 2.28
  noise_density_dbm_per_hz: -174.0
  bandwidth_hz: 1000000.0
  uav_transmit_power_w: 40.0
  terminal_transmit_power_w: 0.1
  power_split: 0.8
  min_rate_bps: 22000000.0
  harvest_max_w: 0.024
  harvest_a: 150.0
  harvest_b_w: 0.014
  task_probability: 0.5
  task_bits: 1000.0
  cycles_per_bit: 100.0
  uplink_overhead_bits: 100.0
  downlink_bits: 1000.0
  downlink_overhead_bits: 100.0
  uav_cpu_hz: 5000000000.0
  terminal_cpu_hz: 1000000000.0
  capacitance: 1.0e-28
  cpu_exponent: 3.0
  reserve_j: 1.0e-05
  daily_drain_w: 5.0e-05
  battery_max_j: 0.0008
  battery_min_j: 5.0e-06
  blade_power_w: 79.86
  induced_power_w: 88.63
  tip_speed_mps: 120.0
  hover_induced_velocity_mps: 4.03
  fuselage_drag_ratio: 0.6
  air_density_kg_m3: 1.225
  rotor_solidity: 0.05
  rotor_disc_area_m2: 0.503
reward:
  energy_weight: 0.3
  fairness_weight: 1.0
  bias_weight: 0.5
  bias_base: 50.0
  charging_bonus: 300.0
  out_of_bound_penalty: 800.0
layout:
  kind: blobs
  preset: uniform
  area_m:
  - -150.0
  - -150.0
  - 150.0
  - 150.0
  n_terminals: 5
  min_spacing_m: 2.0
  blob_counts:
  - 14
  - 10
  - 8
  - 6
  - 5
  - 4
  blob_std_m: 7.0
  n_background: 5
  coords_m: null
  seed: 11
  battery_init_low_fraction: 0.25
  battery_init_high_fraction: 0.75
  battery_resample: false
fleet:
  n_uavs: 6
  clustering: kmeans
  start: centre
  depot_m:
  - 0.0
  - 0.0
  region_margin_m: 5.0
  kmeans_inits: 10
observation:
  mode: rich
  max_terminals: null
  order: index
  rank: false
  triage: false
action:
  mode: velocity
  residual: none
  residual_scale: 0.5
  snap: slot
agent:
  algorithm: sac_sk
  sharing: shared
  profile: cpu
  id_in_obs: false
  hyperparameters:
    set_encoder: true
    policy_head: categorical
    demonstrations: null
    demo_episodes: 40
    demo_bc: 0
    demo_bc_normalise: false
    demo_pretrain: 0
    learning_starts: 3000
    reward_scale: 0.01
    window: 1
    set_attention: 1
    entropy_ratio: 0.1
    time_limit: termination
train:
  steps: 3000
  eval_interval: 0
  eval_episodes: 2
  checkpoint_interval: 6000
  seed: 1
  reset_seed: null
  torch_threads: 1
  jobs: 1
  tensorboard: false
eval:
  episodes: 50
  seed: 10000
  seeds: null
  validation_seed: 20000
  validation_episodes: 50
  split: validation
  baselines:
  - triage
  oracle:
    beam_width: 16
    hover: true
    speeds:
    - max
  choice:
    rule: null
    seeds:
    - 0
    - 1
    - 2
    - 3
    - 4
    - 5
    - 6
    - 7
    - 8
    - 9
    - 10
    - 11
    - 12
    - 13
    - 14
    - 15
    - 16
    - 17
    - 18
    - 19
  cluster_3d: null
