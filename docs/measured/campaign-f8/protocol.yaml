# The second equal-budget campaign (issue 15), run with ../campaign-10k/campaign.py
# --results docs/measured/campaign-f8: that campaign's overrides, and these.
overrides:
  # Eight decisions per gradient step, for every off-policy method (one protocol for all):
  # at one per step TaEc-RL did not learn the roundabout by 10k; at eight it did on one
  # seed of three by 5k (docs/measured/ratio_lr_probe/, sections 3-4).
  methods.sac.train_freq: 8
# Minutes per 10k run, two at once on the 2-core VM, from the 5k probes at train_freq 8
# (TaEc-RL 27, SAC-constant 25) and the one-step methods' campaign-10k rates x 8 steps.
# The highway, measured 2026-12-21 (jobs.csv): a step there costs 3-4x a roundabout step
# (benchmarks/recording.py: 10 ms against 2.3 ms), and the T-step methods make 80 steps an
# iteration, so its TaEc-RL run takes about 2.5 h, not 55 min; SAC-constant makes the same
# steps. Flat TaEc-RL and SAC took 38 and 40 min there beside another run.
minutes:
  {taec: 55.0, sac_constant: 50.0, flat_taec: 25.0, sac: 25.0, ppo: 30.0,
   highway/taec: 150.0, highway/sac_constant: 150.0, highway/flat_taec: 40.0, highway/sac: 40.0}
