# The quick profile: the whole pipeline, every stage kind of dvc.yaml (generate, 3
# libraries, 6 VAEs, 3 scenarios, the grid of 15 train and 6 ablation runs, their cells,
# aggregate), in under half an hour on this 2-core machine. It shows the pipeline working; it
# is not a reproduction (params.yaml's runs are 10x longer, on 3 seeds).
#   make repro PROFILE=quick    # dvc exp run -n quick with these keys; dvc exp show lists it
#
# MEASURED from a fresh clone at 1e5aaa8 on 2026-12-25, alone on this 2-core VM (AMD
# EPYC): `make repro PROFILE=quick` took 1403 s (23.4 min), rc 0, make setup included
# (106 s); timeline in docs/measured/quick-44/timeline.txt:
#   make setup (fresh clone)                      1.8 min
#   plan + profile check                          0.3
#   generate + library x 3                        0.7
#   vae x 6 (T = 1, 10, 20; z = 2, 5), 8 epochs   6.2
#   scenario x 3 (10 reference episodes each)     1.3
#   grid: 15 train runs x 1k + 6 ablation x 500, 2 at once   11.1
#   train x 15 + ablation x 6 cells               1.8
#   aggregate                                     0.1
# Before it, `python -m taec.plan --profile quick` said 1.2 CPU-hours, ~0.8 h wall at 2
# runs at once and 0.4 GB (it wrote 446 MB): its run rates are campaign-c4's wall time
# beside 2-4 runs on a slower day; the runs took 0.40x their estimate
# (docs/measured/quick-44/compare.txt).

train:
  seeds: [0]               # one seed: the grid's 21 runs, 2 at once
  iterations: 1000         # campaign-c4: highway TaEc-RL at 1.00 from its 1k evaluation
  eval_every: 250          # 5 evaluations: 0, 250, 500, 750, 1000
  eval_episodes: 5         # and 5 evaluation seeds for the scenario stages' drivers
  checkpoint_every: 500    # a killed run resumes from its last 500

ablation:
  seeds: [0]
  latent_dims: [2, 5]      # every horizon (1, 10, 20), two latents: 6 runs
  iterations: 500          # T = 20 runs cost 8 min per 1k: 3 evaluations (0, 250, 500)

vae:
  latent_dims: [2, 5]      # z = 5 is the main model; 2 for the ablation's second latent
  epochs: 8                # of 40: T10_z2 was at val ADE 0.113 m at epoch 8, 0.104 at 40

scenarios:
  preview_episodes: 2      # scripted episodes recorded per scenario (params.yaml: 10)
  reference_episodes: 10   # seeds for the careful, sighted and follower drivers (100)

# Budgets that these runs reach (a run takes 1-4 min; about 10 simulator steps an
# iteration at T = 10, 1 for SAC, 6 for PPO).
report:
  iteration_budgets: [250, 500, 1000]
  wall_time_budgets_s: [60, 120, 240]
  env_step_budgets: [1000, 5000, 10000]
