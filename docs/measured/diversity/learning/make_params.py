"""Learning-comparison params (issue 14): params.yaml of main + the learning-check budget."""

import sys

import yaml

src, space, seed, out = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
p = yaml.safe_load(open(src))
if space == "current":  # the skill space before issue 14 (the paper's one cubic)
    p["speed_profile"]["a0_mps2"] = {"min": -2.0, "max": 2.0, "count": 3}
    p["speed_profile"]["settle_times_s"] = None
    p["speed_profile"]["ramp_accels_mps2"] = None
p["train"].update(
    seeds=[seed], iterations=5000, eval_every=500, checkpoint_every=1000, executor="sequential"
)
p["recording"]["enabled"] = False
p["methods"]["sac"]["learning_starts"] = 1000
head = (
    f"# Issue 14 comparison, {space} skill space, seed {seed}: eval_every 500,"
    " checkpoint_every 1000,\n# executor sequential, recording off,"
    " methods.sac.learning_starts 1000. Written by make_params.py.\n"
)
open(out, "w").write(head + yaml.safe_dump(p, sort_keys=False))
