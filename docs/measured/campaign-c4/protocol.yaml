# The fourth equal-budget campaign (issue 15), run with ../campaign-10k/campaign.py
# --results docs/measured/campaign-c4: campaign-c3's protocol (the first campaign's
# overrides, campaign.py OVERRIDES, on params.yaml with the TD-trained encoder) with the
# latent box at params.yaml's new 1.0, the authors' tanh box (../box_probe/). Nothing else
# changes against campaign-c3.
overrides: {}
