# The third equal-budget campaign (issue 15), run with ../campaign-10k/campaign.py
# --results docs/measured/campaign-c3: the first campaign's overrides (one SAC update per
# decision from one env, 10k iterations, 10 m/s; campaign.py OVERRIDES) on params.yaml as
# of 2026-12-21, whose SAC methods train their shared encoder with the TD loss
# (methods.sac.encoder_loss: critic; ../space_probe/README.md). Its runs were made on
# 6593d20, whose params.yaml had the latent box at 2.0; params.yaml has 1.0 since
# (../box_probe/), so the override keeps this campaign's params what its runs used.
overrides:
  methods.latent_box: 2.0
