# The taec pipeline. `make repro` validates params.yaml, then runs `dvc repro`.
# Outputs persist (DVC does not delete them before a stage runs): every stage validates
# params first and swaps its outputs in atomically, so a failed run loses nothing.
stages:
  generate:
    cmd: python stages/generate.py
    deps:
      - stages/generate.py
      - taec/compose.py
      - taec/lattice.py
      - taec/speed_profile.py
      - taec/params.py
      - taec/io.py
    params:
      - vehicle
      - lattice
      - speed_profile
    outs:
      - data/raw/trajectories.parquet:
          persist: true
      - data/raw/end_nodes.parquet:
          persist: true
    metrics:
      - data/raw/summary.json:
          cache: false
          persist: true

  library:
    matrix:
      horizon: ${library.horizons}
    cmd: python stages/library.py --horizon ${item.horizon}
    deps:
      - data/raw/trajectories.parquet
      - stages/library.py
      - taec/library.py
      - taec/plots.py
      - taec/compose.py
      - taec/params.py
      - taec/io.py
    params:
      - library
      - vehicle.speed_max_mps
    outs:
      - data/library/T${item.horizon}/skills.parquet:
          persist: true
    metrics:
      - data/library/T${item.horizon}/metrics.json:
          cache: false
          persist: true
    plots:
      - data/library/T${item.horizon}/endpoints.csv:
          x: x_m
          y: y_m
          template: scatter
          persist: true
      - data/library/T${item.horizon}/fig3a_paths.png:
          persist: true
      - data/library/T${item.horizon}/fig3b_speed.png:
          persist: true
      - data/library/T${item.horizon}/fig3c_occupancy.png:
          persist: true

  vae:
    matrix:
      horizon: ${library.horizons}
      latent: ${vae.latent_dims}
    cmd: python stages/vae.py --horizon ${item.horizon} --latent ${item.latent}
    deps:
      - data/library/T${item.horizon}/skills.parquet
      - stages/vae.py
      - taec/vae.py
      - taec/vae_train.py
      - taec/vae_plots.py
      - taec/kinematics.py
      - taec/library.py
      - taec/params.py
      - taec/io.py
    params:
      - seed
      - vehicle
      - vae
    outs:
      - data/vae/T${item.horizon}_z${item.latent}/model.pt:
          persist: true
      - data/vae/T${item.horizon}_z${item.latent}/timing.json:
          cache: false
          persist: true
    metrics:
      - data/vae/T${item.horizon}_z${item.latent}/metrics.json:
          cache: false
          persist: true
    plots:
      - data/vae/T${item.horizon}_z${item.latent}/curves.csv:
          x: epoch
          y: val_ade_m
          persist: true
      - data/vae/T${item.horizon}_z${item.latent}/fig_reconstructions.png:
          persist: true
      - data/vae/T${item.horizon}_z${item.latent}/fig9_latent.png:
          persist: true

  scenario:
    matrix:
      name: ${scenarios.names}
    cmd: python stages/scenario.py --name ${item.name}
    deps:
      - stages/scenario.py
      - taec/envs
      - taec/params.py
    params:
      - vehicle
      - scenarios
      - reward
      - bev
    outs:
      - data/scenarios/${item.name}/bev_channels.png:
          persist: true
    metrics:
      - data/scenarios/${item.name}/summary.json:
          cache: false
          persist: true
