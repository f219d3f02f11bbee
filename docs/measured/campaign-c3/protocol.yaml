# The third equal-budget campaign (issue 15), run with ../campaign-10k/campaign.py
# --results docs/measured/campaign-c3: the first campaign's overrides (one SAC update per
# decision from one env, 10k iterations, 10 m/s; campaign.py OVERRIDES) on params.yaml as
# of 2026-12-21, whose SAC methods train their shared encoder with the TD loss
# (methods.sac.encoder_loss: critic; ../space_probe/README.md). Nothing else changes.
overrides: {}
