# One factor against campaign-c4 (issue 15 §1): the discount per 0.1-s step, 0.99 (the
# authors') -> 0.997, for every method alike (a k-step decision discounts by
# gamma_step ** k). Why: at 0.99 the careful driver, who finishes all 20 evaluation
# episodes, has a lower discounted return than SAC policies that crash in 15-28 % of
# them (../campaign-c4/probes/objective.txt). At 0.997, a horizon of about one episode,
# the careful driver leads every trained policy by 2.6 or more. Run with
# ../campaign-10k/campaign.py --results docs/measured/gamma_step_probe; everything else
# is campaign-c4's params.
overrides:
  methods.sac.gamma_step: 0.997
  methods.ppo.gamma_step: 0.997
minutes:
  intersection/taec: 30.0
  intersection/sac: 25.0
