# The third equal-budget campaign (issue 15), run with ../campaign-10k/campaign.py
# --results docs/measured/campaign-c3: the first campaign's overrides (one SAC update per
# decision from one env, 10k iterations, 10 m/s), and the skill space before issue 14.
overrides:
  # The pre-issue-14 skill space: paths are dropped where a profile outruns them, and
  # ramps start at once. On the highway at one decision per update it learned on 2 of 2
  # seeds where issue 14's space learned on none (../space_probe/README.md).
  speed_profile.past_path_end: drop
  speed_profile.ramp_delays_s: null
