# One factor against campaign-c4 (issue 15 §1): a late learning-rate decay for every
# SAC-based method alike. The rate stays at lr (3e-4) for 5,000 gradient steps, then falls
# linearly to 3e-5 at 10,000. Run with ../campaign-10k/campaign.py --results
# docs/measured/lr_probe on a commit that has methods.sac.lr_final; everything else is
# campaign-c4's params (lr_final null there: the constant rate).
overrides:
  methods.sac.lr_final: 3.0e-5
  methods.sac.lr_decay_start: 5000
  methods.sac.lr_decay_end: 10000
