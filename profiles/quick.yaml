# The quick profile: the whole pipeline, every stage kind of dvc.yaml (generate, 3
# libraries, 6 VAEs, 3 scenarios, the grid of 15 train and 6 ablation runs, their cells,
# aggregate), in under an hour on this 2-core machine. It shows the pipeline working; it
# is not a reproduction (params.yaml's runs are 10x longer, on 3 seeds).
#   make repro PROFILE=quick    # dvc exp run -n quick with these keys; dvc exp show lists it
#
# ESTIMATE, not measured (to be measured from a fresh clone): minutes on this VM, with
# the grid stage running 2 runs at once. Rates: campaign-c4's minutes per 1k iterations
# (taec/rates.csv, 2-4 runs at once), the 85.9-s generate + library of issue 45.
#   make setup (fresh clone)                      ~3
#   generate + library x 3 (params.yaml's space)  ~1.5
#   vae x 6 (T = 1, 10, 20; z = 2, 5), 8 epochs   ~3-5 (measured in passing on
#     2026-12-25, 40 epochs: T1_z5 6 s; T10_z2 3.0-4.1 s an epoch on a quiet machine)
#   scenario x 3 (10 reference episodes each)     ~2
#   grid: 15 train runs x 1k iterations (33 run-minutes)
#         + 6 ablation runs x 500 (15 run-minutes), 2 at once   ~25-30
#   train x 15 + ablation x 6 cells, aggregate    ~3-5
#   in all                                        ~40-45 (the budget: 60)
# `python -m taec.plan --profile quick` said 1.2 CPU-hours, ~0.8 h wall at 2 runs at
# once, 0.4 GB, on 2026-12-25 (its rate table; make setup not included).
# Recordings stay at params.yaml's: every evaluation episode, every 20th training one.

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
