# The taec pipeline. `make repro` validates params.yaml, then runs `dvc repro`.
# Each stage lists every taec module it can run (tests/test_dvc_deps.py checks it).
# Stages track the params they read (`params:`), not taec/params.py: a schema change
# (a new key elsewhere) must not rerun a day of training. Every key a stage reads is
# spelled out in params.yaml, so no default in taec/params.py changes a result unseen.
# Outputs persist (DVC does not delete them before a stage runs): every stage validates
# params first and swaps its outputs in atomically, so a failed run loses nothing.
# Metrics and plots are cached like every output: data/ is not in git, so DVC reads an
# experiment's metrics and curves from its cache (`dvc metrics diff`, `dvc plots diff`).
stages:
  generate:
    cmd: python stages/generate.py
    deps:
      - stages/generate.py
      - taec/skills         # the skill half of the paper (III-A), one package
      - taec/io.py
      - taec/layout.py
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
          persist: true

  library:
    matrix:
      horizon: ${library.horizons}
    cmd: python stages/library.py --horizon ${item.horizon}
    deps:
      - data/raw/trajectories.parquet
      - stages/library.py
      - taec/skills
      - taec/kinematics.py
      - taec/figures.py
      - taec/io.py
      - taec/layout.py
      - taec/inputs.py
    params:
      - library
      - vehicle
      - diversity
    outs:
      - data/library/T${item.horizon}/skills.parquet:
          persist: true
    metrics:
      - data/library/T${item.horizon}/metrics.json:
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
      - data/library/T${item.horizon}/fig_diversity.png:
          persist: true

  vae:
    matrix:
      horizon: ${library.horizons}
      latent: ${vae.latent_dims}
    cmd: python stages/vae.py --horizon ${item.horizon} --latent ${item.latent}
    deps:
      - data/library/T${item.horizon}/skills.parquet
      - stages/vae.py
      - taec/vae            # the skill VAE (III-B), one package
      - taec/skills
      - taec/kinematics.py
      - taec/figures.py
      - taec/io.py
      - taec/layout.py
      - taec/inputs.py
    params:
      - seed
      - vehicle
      - vae
      - diversity
      - methods.latent_box
    outs:
      - data/vae/T${item.horizon}_z${item.latent}/model.pt:
          persist: true
      - data/vae/T${item.horizon}_z${item.latent}/timing.json:
          persist: true
    metrics:
      - data/vae/T${item.horizon}_z${item.latent}/metrics.json:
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
      - data/vae/T${item.horizon}_z${item.latent}/fig_diversity.png:
          persist: true

  scenario:
    matrix:
      name: ${scenarios.names}
    cmd: python stages/scenario.py --name ${item.name}
    deps:
      - stages/scenario.py
      - taec/envs
      - taec/recording
      - taec/io.py
      - taec/layout.py
      - taec/figures.py
      - taec/methods/__init__.py
      - taec/methods/evaluate.py   # the evaluation seeds the careful driver also drives
    params:
      - vehicle
      - scenarios
      - reward
      - bev
      - recording
      - train.eval_episodes
    outs:
      - data/scenarios/${item.name}/bev_channels.png:
          persist: true
      - data/scenarios/${item.name}/recordings:
          persist: true
    metrics:
      - data/scenarios/${item.name}/summary.json:
          persist: true

  # Every out-of-date run of every train and ablation cell, at once (train.workers, or
  # the cores; a Ray cluster's CPUs under RAY_ADDRESS). Each cell depends on its manifest
  # (data/grid/<stage>.json: its runs' keys), which changes only when one of its runs is
  # trained again; the cells then collect the results (taec/grid.py). Its deps and params
  # are those of the train and ablation stages together.
  grid:
    cmd: python stages/grid.py
    deps:
      - data/vae
      - stages/grid.py
      - stages/train.py
      - stages/ablation.py
      - taec/grid.py
      - taec/plan.py
      - taec/profiles.py
      - taec/rates.csv
      - taec/methods
      - taec/envs
      - taec/recording
      - taec/executor.py
      - taec/storage.py
      - taec/malloc.py
      - taec/curves.py
      - taec/provenance.py
      - taec/vae/model.py
      - taec/kinematics.py
      - taec/io.py
      - taec/layout.py
      - taec/inputs.py
      - taec/figures.py
    params:
      - seed
      - vehicle
      - scenarios
      - reward
      - bev
      - methods
      - vae.main_horizon
      - vae.main_latent_dim
      - train
      - ablation
      - recording
    outs:
      - data/grid:
          persist: true

  # RL: one cell per scenario x method; it collects its seeds from the grid stage.
  # Every method depends on the main VAE (a DVC matrix cannot vary deps by method);
  # the baselines only read its horizon.
  train:
    matrix:
      scenario: ${scenarios.names}
      method: ${methods.names}
    cmd: python stages/train.py --scenario ${item.scenario} --method ${item.method}
    deps:
      - data/grid/train@${item.scenario}-${item.method}.json
      - data/vae/T${vae.main_horizon}_z${vae.main_latent_dim}/model.pt
      - stages/train.py
      - taec/methods
      - taec/envs
      - taec/recording
      - taec/grid.py
      - taec/executor.py
      - taec/storage.py
      - taec/malloc.py
      - taec/curves.py
      - taec/provenance.py
      - taec/vae/model.py   # the model only: a change to VAE figures must not rerun RL
      - taec/kinematics.py
      - taec/io.py
      - taec/layout.py
      - taec/inputs.py
      - taec/figures.py
    params:
      - seed
      - vehicle
      - scenarios
      - reward
      - bev
      # Each cell tracks its own method's override only: changing one method's
      # override reruns that method's cells (sac / ppo are shared, so both are tracked).
      - methods.latent_box
      - methods.encoder
      - methods.features_dim
      - methods.sac
      - methods.ppo
      - methods.overrides.${item.method}
      - vae.main_horizon
      - vae.main_latent_dim
      - train.seeds
      - train.iterations
      - train.eval_every
      - train.eval_episodes
      - train.n_envs
      - recording
    outs:
      - data/runs/${item.scenario}/${item.method}:
          persist: true
      - data/summary/train/${item.scenario}/${item.method}/curve.png:
          persist: true
    metrics:
      - data/summary/train/${item.scenario}/${item.method}/metrics.json:
          persist: true
    plots:
      - data/summary/train/${item.scenario}/${item.method}/curve.csv:
          x: iteration
          y: success_rate
          persist: true

  # Ablation (highway): TaEc-RL over skill horizon x latent size.
  ablation:
    matrix:
      horizon: ${ablation.horizons}
      latent: ${ablation.latent_dims}
    cmd: python stages/ablation.py --horizon ${item.horizon} --latent ${item.latent}
    deps:
      - data/grid/ablation@${item.horizon}-${item.latent}.json
      - data/vae/T${item.horizon}_z${item.latent}/model.pt
      - stages/ablation.py
      - taec/methods
      - taec/envs
      - taec/recording
      - taec/grid.py
      - taec/executor.py
      - taec/storage.py
      - taec/malloc.py
      - taec/curves.py
      - taec/provenance.py
      - taec/vae/model.py   # the model only: a change to VAE figures must not rerun RL
      - taec/kinematics.py
      - taec/io.py
      - taec/layout.py
      - taec/inputs.py
      - taec/figures.py
    params:
      - seed
      - vehicle
      - scenarios
      - reward
      - bev
      - methods.latent_box
      - methods.encoder
      - methods.features_dim
      - methods.sac
      - methods.overrides.taec
      - train.eval_every
      - train.eval_episodes
      - train.n_envs
      - ablation
      - recording
    outs:
      - data/ablation/T${item.horizon}_z${item.latent}:
          persist: true
      - data/summary/ablation/T${item.horizon}_z${item.latent}/curve.png:
          persist: true
    metrics:
      - data/summary/ablation/T${item.horizon}_z${item.latent}/metrics.json:
          persist: true
    plots:
      - data/summary/ablation/T${item.horizon}_z${item.latent}/curve.csv:
          x: iteration
          y: success_rate
          persist: true

  # The paper's evidence from every run: tables, Fig. 3/7/9/10, REPORT.md with the
  # claims checked, summary metrics and the per-method curves of the top-level plots.
  aggregate:
    cmd: python stages/aggregate.py
    deps:
      - stages/aggregate.py
      - taec/report
      - taec/curves.py
      - taec/provenance.py
      - taec/methods       # the method registry: labels and colours
      - taec/envs
      - taec/recording
      - taec/vae/model.py
      - taec/kinematics.py
      - taec/io.py
      - taec/layout.py
      - taec/figures.py
      - data/runs
      - data/ablation
      - data/library
      - data/vae
      - data/scenarios
    params:
      - scenarios.names
      - methods.names
      - train.seeds
      - train.iterations
      - train.eval_every     # the "Protocol:" line of every table and figure
      - train.eval_episodes  # and the Wilson intervals
      - train.n_envs
      - methods.sac
      - methods.ppo
      - vehicle.speed_max_mps
      - ablation
      - library.horizons
      - vae.latent_dims
      - vae.main_horizon
      - vae.main_latent_dim
      - report
    outs:
      - data/report/REPORT.md:
          persist: true
      - data/report/tables:
          persist: true
      - data/report/figures:
          persist: true
      - data/report/plots:
          persist: true
    metrics:
      - data/report/summary.json:
          persist: true

# Fig. 7 and Fig. 10 as DVC plots: one curve per method (per ablation cell), the band
# is mean +- std over seeds. `dvc plots show` / `dvc plots diff A B`; offline: README.
plots:
  - fig7_highway_success_rate_vs_iterations:
      template: taec_band
      x: iteration
      x_label: iterations (gradient steps)
      y_label: success rate
      y:
        data/report/plots/highway/taec.csv: success_rate
        data/report/plots/highway/flat_taec.csv: success_rate
        data/report/plots/highway/sac.csv: success_rate
        data/report/plots/highway/sac_constant.csv: success_rate
        data/report/plots/highway/ppo.csv: success_rate
  - fig7_highway_success_rate_vs_wall_time:
      template: taec_band
      x: wall_time_s
      x_label: wall time [s]
      y_label: success rate
      y:
        data/report/plots/highway/taec.csv: success_rate
        data/report/plots/highway/flat_taec.csv: success_rate
        data/report/plots/highway/sac.csv: success_rate
        data/report/plots/highway/sac_constant.csv: success_rate
        data/report/plots/highway/ppo.csv: success_rate
  - fig7_highway_road_completion_vs_iterations:
      template: taec_band
      x: iteration
      x_label: iterations (gradient steps)
      y_label: road completion
      y:
        data/report/plots/highway/taec.csv: road_completion
        data/report/plots/highway/flat_taec.csv: road_completion
        data/report/plots/highway/sac.csv: road_completion
        data/report/plots/highway/sac_constant.csv: road_completion
        data/report/plots/highway/ppo.csv: road_completion
  - fig7_highway_road_completion_vs_wall_time:
      template: taec_band
      x: wall_time_s
      x_label: wall time [s]
      y_label: road completion
      y:
        data/report/plots/highway/taec.csv: road_completion
        data/report/plots/highway/flat_taec.csv: road_completion
        data/report/plots/highway/sac.csv: road_completion
        data/report/plots/highway/sac_constant.csv: road_completion
        data/report/plots/highway/ppo.csv: road_completion
  - fig7_roundabout_success_rate_vs_iterations:
      template: taec_band
      x: iteration
      x_label: iterations (gradient steps)
      y_label: success rate
      y:
        data/report/plots/roundabout/taec.csv: success_rate
        data/report/plots/roundabout/flat_taec.csv: success_rate
        data/report/plots/roundabout/sac.csv: success_rate
        data/report/plots/roundabout/sac_constant.csv: success_rate
        data/report/plots/roundabout/ppo.csv: success_rate
  - fig7_roundabout_success_rate_vs_wall_time:
      template: taec_band
      x: wall_time_s
      x_label: wall time [s]
      y_label: success rate
      y:
        data/report/plots/roundabout/taec.csv: success_rate
        data/report/plots/roundabout/flat_taec.csv: success_rate
        data/report/plots/roundabout/sac.csv: success_rate
        data/report/plots/roundabout/sac_constant.csv: success_rate
        data/report/plots/roundabout/ppo.csv: success_rate
  - fig7_roundabout_road_completion_vs_iterations:
      template: taec_band
      x: iteration
      x_label: iterations (gradient steps)
      y_label: road completion
      y:
        data/report/plots/roundabout/taec.csv: road_completion
        data/report/plots/roundabout/flat_taec.csv: road_completion
        data/report/plots/roundabout/sac.csv: road_completion
        data/report/plots/roundabout/sac_constant.csv: road_completion
        data/report/plots/roundabout/ppo.csv: road_completion
  - fig7_roundabout_road_completion_vs_wall_time:
      template: taec_band
      x: wall_time_s
      x_label: wall time [s]
      y_label: road completion
      y:
        data/report/plots/roundabout/taec.csv: road_completion
        data/report/plots/roundabout/flat_taec.csv: road_completion
        data/report/plots/roundabout/sac.csv: road_completion
        data/report/plots/roundabout/sac_constant.csv: road_completion
        data/report/plots/roundabout/ppo.csv: road_completion
  - fig7_intersection_success_rate_vs_iterations:
      template: taec_band
      x: iteration
      x_label: iterations (gradient steps)
      y_label: success rate
      y:
        data/report/plots/intersection/taec.csv: success_rate
        data/report/plots/intersection/flat_taec.csv: success_rate
        data/report/plots/intersection/sac.csv: success_rate
        data/report/plots/intersection/sac_constant.csv: success_rate
        data/report/plots/intersection/ppo.csv: success_rate
  - fig7_intersection_success_rate_vs_wall_time:
      template: taec_band
      x: wall_time_s
      x_label: wall time [s]
      y_label: success rate
      y:
        data/report/plots/intersection/taec.csv: success_rate
        data/report/plots/intersection/flat_taec.csv: success_rate
        data/report/plots/intersection/sac.csv: success_rate
        data/report/plots/intersection/sac_constant.csv: success_rate
        data/report/plots/intersection/ppo.csv: success_rate
  - fig7_intersection_road_completion_vs_iterations:
      template: taec_band
      x: iteration
      x_label: iterations (gradient steps)
      y_label: road completion
      y:
        data/report/plots/intersection/taec.csv: road_completion
        data/report/plots/intersection/flat_taec.csv: road_completion
        data/report/plots/intersection/sac.csv: road_completion
        data/report/plots/intersection/sac_constant.csv: road_completion
        data/report/plots/intersection/ppo.csv: road_completion
  - fig7_intersection_road_completion_vs_wall_time:
      template: taec_band
      x: wall_time_s
      x_label: wall time [s]
      y_label: road completion
      y:
        data/report/plots/intersection/taec.csv: road_completion
        data/report/plots/intersection/flat_taec.csv: road_completion
        data/report/plots/intersection/sac.csv: road_completion
        data/report/plots/intersection/sac_constant.csv: road_completion
        data/report/plots/intersection/ppo.csv: road_completion
  - fig10_ablation_success_rate_vs_iterations:
      template: taec_band
      x: iteration
      x_label: iterations (gradient steps)
      y_label: success rate
      y:
        data/report/plots/ablation/T1_z2.csv: success_rate
        data/report/plots/ablation/T1_z5.csv: success_rate
        data/report/plots/ablation/T1_z10.csv: success_rate
        data/report/plots/ablation/T10_z2.csv: success_rate
        data/report/plots/ablation/T10_z5.csv: success_rate
        data/report/plots/ablation/T10_z10.csv: success_rate
        data/report/plots/ablation/T20_z2.csv: success_rate
        data/report/plots/ablation/T20_z5.csv: success_rate
        data/report/plots/ablation/T20_z10.csv: success_rate
  - fig10_ablation_road_completion_vs_iterations:
      template: taec_band
      x: iteration
      x_label: iterations (gradient steps)
      y_label: road completion
      y:
        data/report/plots/ablation/T1_z2.csv: road_completion
        data/report/plots/ablation/T1_z5.csv: road_completion
        data/report/plots/ablation/T1_z10.csv: road_completion
        data/report/plots/ablation/T10_z2.csv: road_completion
        data/report/plots/ablation/T10_z5.csv: road_completion
        data/report/plots/ablation/T10_z10.csv: road_completion
        data/report/plots/ablation/T20_z2.csv: road_completion
        data/report/plots/ablation/T20_z5.csv: road_completion
        data/report/plots/ablation/T20_z10.csv: road_completion
