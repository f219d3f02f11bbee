"""The VAE stage's diversity check (:func:`taec.skills.diversity.diversity_rows`) at other
latent boxes than the params' own, for one trained VAE: what each box's decoded skills
cover and how many break the lateral-acceleration limit.

    PYTHONPATH=. python docs/measured/box_probe/diversity_at_box.py MODEL_PT SKILLS_PARQUET \
        PARAMS_YAML BOX [BOX ...]

Prints one line per box and start speed: the shares of the library and of the reference
set that the decoded skills cover, and the share of decoded skills over the limit. At the
params' own box the figures equal the VAE stage's ``metrics.json["diversity"]``.
"""

from __future__ import annotations

import sys

import pandas as pd

from taec.params import load_params
from taec.skills.diversity import diversity_rows
from taec.skills.library import skills_from_frame
from taec.vae.model import SkillVAE


def main() -> None:
    """Command line (module docstring)."""
    model, p = SkillVAE.load(sys.argv[1]), load_params(sys.argv[3])
    skills = skills_from_frame(pd.read_parquet(sys.argv[2]))
    for box in map(float, sys.argv[4:]):
        rows, _ = diversity_rows(p.vehicle, p.diversity, skills, model, box, p.seed)
        for r in rows:
            print(
                f"box {box:g}  v0 {r['v0_mps']:4.1f} m/s: covers library "
                f"{r['decoder_covers_library']:6.1%}  covers reference "
                f"{r['decoder_covers_reference']:6.1%}  over lat-accel limit "
                f"{r['decoder_over_lat_accel']:6.1%}"
            )


if __name__ == "__main__":
    main()
