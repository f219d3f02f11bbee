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
