# One factor against campaign-c4 (issue 15 §1): 20k iterations instead of 10k. Every
# probe so far (box, alpha, lr decay, gamma_step, update ratio) left TaEc-RL's
# intersection final window at 0.73-0.81, and its curve still climbs at 10k; this asks
# whether the budget is the limit. Everything else is campaign-c4's params, so the first
# 10k iterations of each run should repeat campaign-c4's run of the same seed. Run with
# ../campaign-10k/campaign.py --results docs/measured/long_probe.
overrides:
  train.iterations: 20000
  report.iteration_budgets: [2500, 5000, 10000, 20000]
minutes:
  intersection/taec: 80.0
  intersection/sac: 50.0
