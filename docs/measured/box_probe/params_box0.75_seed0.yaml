seed: 0
vehicle:
  length_m: 5.0
  cg_to_rear_m: 2.5
  speed_min_mps: 0.0
  speed_max_mps: 10.0
  accel_max_mps2: 5.0
  steer_max_rad: 0.7853981633974483
  lat_accel_max_mps2: 6.0
  dt_s: 0.1
lattice:
  longitudinal_m:
    min: 4.0
    max: 64.0
    count: 16
  lateral_m:
    min: -16.0
    max: 16.0
    count: 17
  heading_deg:
    min: -90.0
    max: 90.0
    count: 13
  newton_max_iter: 40
  newton_tol_m: 1.0e-06
  max_length_ratio: 2.0
speed_profile:
  horizon_s: 4.0
  v0_mps:
    min: 0.0
    max: 10.0
    count: 5
  a0_mps2:
    min: -5.0
    max: 5.0
    count: 5
  v_end_mps:
    min: 0.0
    max: 10.0
    count: 5
  settle_times_s:
  - 1.0
  - 2.0
  - 4.0
  ramp_accels_mps2:
  - -5.0
  - -4.0
  - -3.0
  - -2.0
  - 2.0
  - 3.0
  - 4.0
  - 5.0
  ramp_delays_s:
  - 0.0
  - 2.0
  min_path_fraction: 0.5
  past_path_end: continue_straight
library:
  horizons:
  - 1
  - 10
  - 20
  bins:
    x_m: 0.5
    y_m: 0.2
    heading_deg: 2.0
    v_mps: 0.5
    arc_m: 0.5
diversity:
  v0_mps:
  - 2.0
  - 5.0
  - 8.0
  steer_grid: 61
  accel_grid: 41
  decoder_samples: 100000
  library_window_mps: 0.5
  tol_xy_m: 0.5
  tol_heading_deg: 5.0
  tol_v_mps: 0.5
vae:
  latent_dims:
  - 2
  - 3
  - 5
  - 10
  main_horizon: 10
  main_latent_dim: 5
  hidden: 64
  embed: 64
  beta_kl: 0.001
  loss:
    position: 1.0
    speed: 1.0
    heading: 1.0
    final_position: 0.1
  lr: 0.002
  batch_size: 256
  epochs: 40
  val_fraction: 0.1
  checkpoint_every: 1
  device: auto
  cpu_threads: 2
scenarios:
  names:
  - highway
  - roundabout
  - intersection
  preview_episodes: 10
  reference_episodes: 100
  traffic_density: 0.3
  stock_traffic: false
  route_corridor_m: 4.0
  goal_tolerance_m: 1.0
  highway:
    duration_s: 30.0
    route_length_m: 250.0
    lanes: 4
    speed_limit_mps: 18.0
    ego_speed_mps: 10.0
    traffic_density: null
  roundabout:
    duration_s: 25.0
    exit: nxs
    exit_distance_m: 20.0
    approach_m: null
    ego_speed_mps: 8.0
    traffic_density: null
  intersection:
    duration_s: 30.0
    exit: o1
    exit_distance_m: 60.0
    approach_m: 20.0
    ego_speed_mps: 8.0
    traffic_density: null
reward:
  driving: 0.2
  speed: 0.05
  low_speed: -0.04
  low_speed_mps: 4.0
  heading: -0.15
  jerk_bonus: 0.03
  jerk: -0.6
  jerk_scale_mps3: 100.0
  success: 10.0
  crash: -4.0
  off_road: -5.0
  timeout: -5.0
  terminal_replaces_step: true
bev:
  size_px: 64
  m_per_px: 0.8
  ego_history: 10
methods:
  names:
  - taec
  - flat_taec
  - sac
  - sac_constant
  - ppo
  latent_box: 0.75
  encoder: lean
  features_dim: 128
  sac:
    lr: 0.0003
    gamma_step: 0.99
    gamma: null
    tau: 0.005
    batch_size: 64
    buffer_size: 100000
    learning_starts: 0
    train_freq: 1
    gradient_steps: 1
    ent_coef: 0.2
    initial_ent_coef: 0.2
    target_entropy: auto
    encoder_loss: critic
  ppo:
    lr: 0.0003
    gamma_step: 0.99
    gamma: null
    n_steps: 2048
    batch_size: 64
    n_epochs: 10
  overrides:
    taec: {}
    flat_taec: {}
    sac: {}
    sac_constant: {}
    ppo: {}
train:
  seeds:
  - 0
  iterations: 10000
  eval_every: 1000
  eval_episodes: 20
  n_envs: 1
  checkpoint_every: 1000
  executor: sequential
  cpus_per_run: 1
  max_retries: 2
  storage: null
  device: auto
ablation:
  scenario: highway
  horizons:
  - 1
  - 10
  - 20
  latent_dims:
  - 2
  - 3
  - 5
  - 10
  seeds:
  - 0
  iterations: 10000
recording:
  enabled: true
  formats:
  - mcap
  - rrd
  train_every_episodes: 20
  bev_every_steps: 1
  scene_radius_m: 150.0
report:
  iteration_budgets:
  - 2500
  - 5000
  - 10000
  wall_time_budgets_s:
  - 300
  - 600
  - 1200
  env_step_budgets:
  - 10000
  - 50000
  - 100000
  success_thresholds:
  - 0.6
  - 0.9
  final_window: 3
