# One factor against campaign-c4 (issue 15 §0-§1): four decisions per gradient step
# instead of one, for every SAC-based method alike. The authors made one update per 50
# decisions (REFERENCE §2b); campaign-c4 makes one per decision, so at 10k iterations its
# agents have seen 1/50 of the authors' data. methods.sac.train_freq: 4 with one env
# collects 4 decisions between updates (gradient_steps stays 1). Run with
# ../campaign-10k/campaign.py --results docs/measured/ratio_probe; everything else is
# campaign-c4's params.
overrides:
  methods.sac.train_freq: 4
minutes:
  intersection/taec: 40.0
  intersection/sac: 35.0
  intersection/sac_constant: 40.0
  intersection/flat_taec: 35.0
