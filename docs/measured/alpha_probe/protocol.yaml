# One factor against campaign-c4 (issue 15 §1): SAC's entropy coefficient auto-tuned
# towards SB3's target entropy -dim(A), as the paper's text says, instead of the authors'
# code's fixed 0.2, for every SAC-based method alike. Run with ../campaign-10k/campaign.py
# --results docs/measured/alpha_probe on campaign-c4's commit (c590c2c); everything else is
# campaign-c4's params.
overrides:
  methods.sac.ent_coef: auto
