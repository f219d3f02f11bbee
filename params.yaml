# taec parameters: the protocol of the published results, campaign-c4's
# (docs/measured/campaign-c4/params.yaml; tests/test_drift.py keeps the two equal). It
# follows the authors' code (REFERENCE §2b), their 10 m/s top speed included, except where
# a comment gives the reason: one SAC update per decision from one env, 10k iterations, a
# decoder that reads the latent itself. Profiles change a few keys and run as DVC
# experiments (`make repro PROFILE=NAME`, profiles/*.yaml):
# authors (their code's budgets: 100k iterations, 20 envs, 1 update per 50 decisions),
# quick (the whole pipeline in under an hour) and smoke (what CI runs).
# Every stage validates this file at start.
# Units: metres, seconds, radians, m/s, unless a key ends in _deg.
seed: 0

# highway-env's kinematic bicycle (Vehicle.step) and its ContinuousAction limits.
vehicle:
  length_m: 5.0          # wheelbase l_f + l_r = Vehicle.LENGTH [m]
  cg_to_rear_m: 2.5      # l_r = LENGTH / 2 [m]
  speed_min_mps: 0.0     # speed_range[0]: no reversing [m/s]
  # speed_range[1] [m/s]: the authors' decoder clamp and bicycle (REFERENCE §2b); at 15
  # TaEc-RL raced into the roundabout's ring (docs/measured/protocol_probe/)
  speed_max_mps: 10.0
  accel_max_mps2: 5.0    # acceleration_range (-5, 5) [m/s^2]
  steer_max_rad: 0.7853981633974483  # steering_range ±pi/4 [rad]
  lat_accel_max_mps2: 6.0  # v^2 kappa limit for skills; the kinematic model has none [m/s^2]
  dt_s: 0.1              # simulation = policy = 10 Hz [s]

# End nodes in the ego frame, joined to the origin by cubic curvature spirals.
lattice:
  longitudinal_m: {min: 4.0, max: 64.0, count: 16}    # 4 m steps
  lateral_m: {min: -16.0, max: 16.0, count: 17}       # 2 m: half a lane; ±2 lanes = ±8 m
  heading_deg: {min: -90.0, max: 90.0, count: 13}     # 15 deg steps
  newton_max_iter: 40
  newton_tol_m: 1.0e-6
  max_length_ratio: 2.0  # drop spirals longer than 2x their chord (loops)

# Cubic speed profiles: v(0)=v0, v'(0)=a0, v(T_h)=v_end, v'(T_h)=0.
speed_profile:
  horizon_s: 4.0                                   # T_h [s] = 40 steps
  v0_mps: {min: 0.0, max: 10.0, count: 5}          # 2.5 m/s steps up to the top speed
  a0_mps2: {min: -5.0, max: 5.0, count: 5}
  v_end_mps: {min: 0.0, max: 10.0, count: 5}       # as v0: 2.5 m/s steps to the top speed
  # Skill diversity (issue 14, docs/measured/diversity): cubics that settle at 1, 2 or 4 s,
  # and constant-acceleration ramps (a documented deviation from the paper's cubics:
  # hard braking / accelerating for a whole second). null / null: the paper's one cubic.
  settle_times_s: [1.0, 2.0, 4.0]   # the cubic reaches v_end here, then holds it [s]
  ramp_accels_mps2: [-5.0, -4.0, -3.0, -2.0, 2.0, 3.0, 4.0, 5.0]  # v0 + a t, held at v_end
  ramp_delays_s: [0.0, 2.0]  # a ramp holds v0 until then: slow into a turn, then out of it [s]
  min_path_fraction: 0.5  # a trajectory drives at least half of its path
  past_path_end: continue_straight  # a profile longer than its path goes on straight; drop: no pair

# Slicing (window T, stride max(1, T/2)) and the 5-D lookup-table filter.
library:
  horizons: [1, 10, 20]  # skill horizons T [steps]; the main model uses 10
  bins:                  # cell sizes for a 1-s skill; x, y, heading, arc scale with T*dt
    x_m: 0.5
    y_m: 0.2
    heading_deg: 2.0
    v_mps: 0.5
    arc_m: 0.5

# Skill diversity (issue 14): the library and vae stages report which share of the smooth
# feasible 1-skill manoeuvres (steering linear in time, constant acceleration, within the
# vehicle limits above) their skills reach, in metrics.json and fig_diversity.png.
diversity:
  v0_mps: [2.0, 5.0, 8.0]  # initial speeds of the reference sets [m/s], within the top speed
  steer_grid: 61         # steering values at the start and at the end, each
  accel_grid: 41         # constant accelerations in [-accel_max, accel_max]
  decoder_samples: 100000  # uniform latents over the RL box per v0 (vae stage)
  library_window_mps: 0.5  # library skills starting within this of v0 [m/s]
  tol_xy_m: 0.5          # covered: an end state within 0.5 m,
  tol_heading_deg: 5.0   # 5 deg
  tol_v_mps: 0.5         # and 0.5 m/s

# Skill VAE (Sec. III-B): LSTM encoder -> Gaussian z; autoregressive LSTM decoder -> T
# controls integrated by highway-env's bicycle. One model per horizon x latent size.
vae:
  latent_dims: [2, 3, 5, 10]  # 3: the latent of the authors' final runs (REFERENCE §2b)
  main_horizon: 10       # the model RL uses: T = 10, z = 5
  main_latent_dim: 5     # the paper's text; the authors' final runs used 3 (REFERENCE §2b)
  hidden: 64
  embed: 64
  beta_kl: 0.001
  latent_squash: none   # tanh: the authors' VAE (REFERENCE §2); worse at the intersection (docs/measured/squash_probe)
  loss: {position: 1.0, speed: 1.0, heading: 1.0, final_position: 0.1}
  lr: 0.002              # Adam, cosine-decayed to 0 over the epochs
  batch_size: 256
  epochs: 40
  val_fraction: 0.1
  checkpoint_every: 1
  device: auto           # auto: CUDA when present
  cpu_threads: 2         # torch threads on CPU: the model's bytes depend on it, not on the machine

# Driving scenarios on highway-env (simulation = policy = 10 Hz, ContinuousAction).
scenarios:
  names: [highway, roundabout, intersection]
  preview_episodes: 10   # scripted episodes the `scenario` stage records
  reference_episodes: 100  # seeds over which it measures the careful, sighted and follower drivers
  traffic_density: 0.3   # 0.3 = highway-env's own default traffic (cars/s too); per scenario below
  stock_traffic: false   # true: highway-env's own NPCs (reversing, no yielding), for comparison
  sim_core: fast         # fast: compiled traffic core; reference: highway-env's objects (same trajectories)
  route_corridor_m: 4.0  # farther from the route (one lane width) ends the episode off_road
  goal_tolerance_m: 1.0  # success: progress >= route length - tolerance
  highway:               # highway-v0
    duration_s: 30.0
    route_length_m: 250.0
    lanes: 4
    speed_limit_mps: 18.0  # traffic spawns at 0.7-0.8 of it
    ego_speed_mps: 10.0
    traffic_density: null  # null: scenarios.traffic_density
  roundabout:            # roundabout-v1: enter south, leave by the north exit
    duration_s: 25.0     # 20 s timed the careful driver out behind ring traffic at 7.7-8.5 m/s
    exit: nxs
    exit_distance_m: 20.0
    approach_m: null     # null: highway-env's start
    ego_speed_mps: 8.0
    traffic_density: null
  intersection:          # intersection-v2: the left turn
    duration_s: 30.0     # 20 s timed the careful driver out waiting for gaps
    exit: o1
    exit_distance_m: 60.0
    approach_m: 20.0     # stock starts 25-45 m out: driving straight on earned 0.51-0.59
    ego_speed_mps: 8.0
    traffic_density: null  # the authors' runs used 0.45 here (REFERENCE §2b)

# Per-step reward: c1 driving + c2 speed + c3 termination + c4 jerk (authors' dense reward).
reward:
  driving: 0.2           # per metre of route progress x lateral factor
  speed: 0.05            # x v / v_max
  low_speed: -0.04       # while v < low_speed_mps
  low_speed_mps: 4.0
  heading: -0.15         # x |heading error to lane| [rad]
  jerk_bonus: 0.03
  jerk: -0.6             # x tanh(|jerk| / jerk_scale_mps3)
  jerk_scale_mps3: 100.0
  success: 10.0
  crash: -4.0
  off_road: -5.0
  timeout: -5.0
  terminal_replaces_step: true

# Bird's-eye view: 5 x size_px x size_px uint8, ego-centred, rotated with the ego.
bev:
  size_px: 64
  m_per_px: 0.8          # 51 m across (paper: 200 px x 0.25 m = 50 m)
  ego_history: 10

# RL methods (paper Sec. III-C, IV): TaEc-RL and its baselines, on Stable-Baselines3.
methods:
  names: [taec, flat_taec, sac, sac_constant, ppo]
  # SAC action [-1, 1]^d -> z in [-1, 1]^d: the authors' z = tanh(sample) (REFERENCE
  # §2b). At 2.0 (before 2026-12-21) roundabout TaEc-RL learned to stop (0 % to 10k)
  # where 1.0 reached 85 % on seeds 0 and 1: docs/measured/box_probe/
  latent_box: 1.0
  encoder: lean          # lean: BevSpeedExtractor (3 convs); nature: SB3 default NatureCNN
  features_dim: 128      # lean encoder output
  # As the authors' code (REFERENCE §2b): batch 64, gamma 0.99 per 0.1-s step compounded
  # over a decision's steps (0.904 per 1-s skill), alpha fixed at 0.2, no random warm-up.
  # The paper's text says alpha is auto-tuned: `ent_coef: auto` gives that. Unlike it, one
  # update per decision from one env (train_freq, gradient_steps; train.n_envs): theirs,
  # 100 updates after every 5000 decisions from 20 envs, is profiles/authors.yaml.
  # encoder_loss critic: the TD loss trains the shared BEV encoder (SAC-AE, DrQ); with
  # actor (SB3's shared mode) most highway policies played one skill whatever the state
  # (docs/measured/space_probe/).
  sac:
    lr: 0.0003
    gamma_step: 0.99
    gamma: null
    tau: 0.005
    batch_size: 64
    buffer_size: 100000
    learning_starts: 0
    # One update per decision: the authors' 1 per 50 decisions from 20 envs needs 5M
    # simulator steps per 10k-iteration run (REFERENCE §2b), weeks of this machine for the grid
    train_freq: 1
    gradient_steps: 1
    ent_coef: 0.2
    initial_ent_coef: 0.2
    target_entropy: auto
    encoder_loss: critic
    lr_final: null       # null: lr throughout
    lr_decay_start: 5000
    lr_decay_end: 10000
  ppo: {lr: 0.0003, gamma_step: 0.99, gamma: null, n_steps: 2048, batch_size: 64, n_epochs: 10}
  # Per-method changes to sac / ppo (their keys), one entry per method: DVC tracks
  # methods.overrides.<method> per train cell, so an override reruns that method only:
  #   dvc exp run -S '++methods.overrides.sac_constant.gamma=0.9'
  overrides: {taec: {}, flat_taec: {}, sac: {}, sac_constant: {}, ppo: {}}

# RL runs: budgets in gradient steps, evaluation on fixed seeds disjoint from training.
train:
  seeds: [0, 1, 2]       # real, distinct seeds (training episodes draw from them)
  iterations: 10000      # gradient steps per run, the paper's figures' (authors' code: 100k)
  eval_every: 1000       # paper: evaluation every 1000 iterations
  eval_episodes: 20      # authors: 20
  n_envs: 1              # training envs per run (authors: 20); one, for one update per decision
  checkpoint_every: 1000 # model + replay buffer + RNG + curve; a killed run resumes here
  executor: local        # local: the seeds of a cell in parallel, spawned processes, no ports
                         # (ray: Ray tasks; a set RAY_ADDRESS always runs on that cluster)
  cpus_per_run: 1        # cores (Ray resources, torch threads) per seed
  workers: null          # runs at once on this machine (grid stage); null: the cores / cpus_per_run
  max_retries: 2         # a seed whose process dies starts again from its checkpoint
  storage: null          # a URI every node reaches (file:///shared/x, s3://b/p); null: data/
  device: auto           # auto: CUDA when present

# Ablation (paper Sec. IV): TaEc-RL over skill horizon x latent size, with the matching
# library and VAE. Evaluation and checkpoints follow `train`.
ablation:
  scenario: highway
  horizons: [1, 10, 20]
  latent_dims: [2, 3, 5, 10]  # the paper's {2, 5, 10} and the authors' final 3
  seeds: [0, 1, 2]
  iterations: 10000      # as train.iterations

# Rollout recordings: data/runs/S/M/seed{k}/recordings/ (index.parquet, *.mcap, *.rrd).
recording:
  enabled: true
  formats: [mcap, rrd]   # mcap: Foxglove; rrd: the Rerun viewer
  # every k-th training episode, lightweight (no BEV); 0: none. Evaluation episodes are all
  # recorded: campaign-c4's 81 runs wrote 3.7 GB at 20
  train_every_episodes: 20
  bev_every_steps: 1     # evaluation episodes carry the BEV every k steps
  scene_radius_m: 150.0  # other vehicles recorded within this distance of the ego [m]

# The aggregate stage (data/report/): tables at these budgets, mean ± std over seeds.
report:
  # Budgets that 10k-iteration runs reach (a run took 8-110 min in campaign-c4)
  iteration_budgets: [2500, 5000, 10000]       # gradient steps; "final" is added
  wall_time_budgets_s: [300, 600, 1200]        # 5, 10, 20 min [s]
  env_step_budgets: [10000, 50000, 100000]     # simulator steps (0.1 s each)
  success_thresholds: [0.6, 0.9]  # iterations to the first seed-mean success >= each
  final_window: 3                 # "final": mean of each seed's last 3 evaluations
