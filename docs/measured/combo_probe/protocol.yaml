# Two factors together against campaign-c4 (issue 15 §1), each measured alone before:
# SAC's entropy coefficient auto-tuned (../alpha_probe/: TaEc-RL at the intersection 0.88
# at 10k against 0.78, final window 0.79 either way) and four decisions per gradient step
# (../ratio_probe/: 0.68 at 2k against 0.32, final window 0.79 either way). Each made
# TaEc-RL learn sooner; this asks whether together they lift the intersection's level.
# Run with ../campaign-10k/campaign.py --results docs/measured/combo_probe; everything
# else is campaign-c4's params.
overrides:
  methods.sac.ent_coef: auto
  methods.sac.train_freq: 4
minutes:
  intersection/taec: 60.0
