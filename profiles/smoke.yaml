# The smoke profile: what CI runs. tests/test_pipeline.py runs `dvc repro` on it in a
# temporary copy (every stage kind of dvc.yaml, in minutes), and tests/helpers.py's TINY,
# which most tests start from, is params.yaml with this file merged over it
# (tests/test_profiles.py checks both). Every key is here to make a stage tiny, not to
# measure anything: nothing it computes is a result.
#   make repro PROFILE=smoke    # the same, as the DVC experiment "smoke"

# The tests' skill space: the schema's 15 m/s top speed and 4-point speed grids on a
# 5 x 5 x 5 lattice, 2-s trajectories, the paper's one cubic per speed pair.
vehicle:
  speed_max_mps: 15.0      # what the tests were written for (params.yaml: 10)
lattice:
  longitudinal_m: {min: 8.0, max: 40.0, count: 5}
  lateral_m: {min: -8.0, max: 8.0, count: 5}
  heading_deg: {min: -60.0, max: 60.0, count: 5}
speed_profile:
  horizon_s: 2.0           # 20 steps: still covers the T = 20 library
  v0_mps: {min: 0.0, max: 15.0, count: 4}
  a0_mps2: {min: -1.0, max: 1.0, count: 2}
  v_end_mps: {min: 0.0, max: 15.0, count: 4}
  settle_times_s: null     # null / null / null: the paper's one cubic, fewer trajectories
  ramp_accels_mps2: null
  ramp_delays_s: null
  past_path_end: drop      # no straight continuation: fewer pairs

# A coarse diversity check.
diversity:
  v0_mps: [5.0, 10.0]
  steer_grid: 9
  accel_grid: 5
  decoder_samples: 500

# Two small VAEs per horizon, two epochs, on the CPU.
vae:
  latent_dims: [2, 5]
  hidden: 16
  embed: 16
  epochs: 2
  device: cpu              # the same bytes on any machine

# One scenario, one preview episode, two reference episodes.
scenarios:
  names: [roundabout]
  preview_episodes: 1
  reference_episodes: 2
  intersection:            # the schema's intersection, as the tests know it
    exit_distance_m: 25.0
    approach_m: null

# Two methods (one in skill space, one on raw controls), a small encoder and buffer.
methods:
  names: [taec, sac_constant]
  latent_box: 2.0          # the tests' box (params.yaml: 1.0)
  features_dim: 32
  sac:
    batch_size: 8
    buffer_size: 500
    learning_starts: 10
  ppo:
    n_steps: 16
    batch_size: 8
    n_epochs: 2
  overrides:               # one entry per method in names: the other three go
    ~flat_taec:
    ~sac:
    ~ppo:

# One seed, 20 iterations, evaluated at 0, 10 and 20 on one episode, one process.
train:
  seeds: [0]
  iterations: 20
  eval_every: 10
  eval_episodes: 1
  checkpoint_every: 10
  executor: sequential
ablation:
  scenario: roundabout
  horizons: [10]
  latent_dims: [2, 5]     # two ablation cells, so the grid has 4 runs to share between 2 workers
  seeds: [0]
  iterations: 20

# Every training episode recorded: the recording code runs on each.
recording:
  train_every_episodes: 1

# Budgets these runs reach.
report:
  iteration_budgets: [10, 20]
  wall_time_budgets_s: [60.0, 3600.0]
  env_step_budgets: [100, 1000]
  final_window: 1
