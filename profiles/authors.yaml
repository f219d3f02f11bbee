# The authors' code's training protocol (REFERENCE §2b; timothijoe/DI-drive,
# `formal_train/`): 20 collector envs, 100 SAC updates at batch 64 after every 5000
# decisions (one update per 50 decisions), 100k iterations, checkpoints every 5000.
# Everything else is params.yaml's, which already follows their code: their 10 m/s top
# speed and skill space, gamma 0.99 per 0.1-s step, alpha fixed at 0.2, evaluation every
# 1000 iterations on 20 episodes, 3 seeds.
#   make repro PROFILE=authors    # dvc exp run -n authors with these keys
# Never run: at one update per 50 decisions a 10k-iteration TaEc-RL run simulates 5M
# steps, so each 100k-iteration run is on the order of 100 CPU-hours, and the grid of 81
# runs months of this 2-core machine (`python -m taec.plan --profile authors` estimates
# it). Meant for a cluster (train.executor: ray) or a GPU.
#
# Not the authors': params.yaml before issue 44 also ran skills to 15 m/s (the authors'
# decoder clamps at 10), which the README's library and diversity tables were measured
# on. That space is vehicle.speed_max_mps 15.0, speed_profile.v0_mps and v_end_mps
# {min: 0.0, max: 15.0, count: 7}, diversity.v0_mps [2.0, 5.0, 8.0, 12.0].

methods:
  sac:
    train_freq: 250        # per env: 20 envs x 250 = 5000 decisions a round
    gradient_steps: 100    # 100 updates a round: one per 50 decisions

train:
  iterations: 100000       # the authors' runs; the paper's figures show to 10k
  n_envs: 20               # their 20 collector envs
  checkpoint_every: 5000   # 20 a run: each writes the whole replay buffer (100k decisions)

ablation:
  iterations: 100000       # as train

# Budgets that 100k-iteration runs reach (params.yaml's before issue 44).
report:
  iteration_budgets: [2500, 5000, 10000, 20000]
  wall_time_budgets_s: [3600, 14400, 43200, 86400]   # 1 h, 4 h, 12 h, 24 h [s]
  env_step_budgets: [100000, 1000000, 5000000]
