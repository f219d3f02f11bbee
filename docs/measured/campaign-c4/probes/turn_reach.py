"""How sharply the decoded skills can turn, by latent box and initial speed (issue 15 §1:
the intersection's off-road failures, in the turn at 4-6 m/s).

    python docs/measured/campaign-c4/probes/turn_reach.py MODEL_PT PARAMS_YAML

Decodes 20,000 uniform latents over [-box, box]^d (:func:`latent_samples`) at each
initial speed, integrates them with the vehicle's bicycle (:func:`decoder_skills`), and
prints the heading change over the skill's T steps [deg]: its 99th percentile and
maximum, and the share of skills turning by more than 30 and 45 degrees. For comparison,
the reference set (every steering ramp and acceleration the vehicle can drive,
:func:`reference_set`) at the same speed.
"""

from __future__ import annotations

import sys

import numpy as np

from taec.params import load_params
from taec.skills.diversity import decoder_skills, latent_samples, reference_set
from taec.vae.model import SkillVAE


def turn_deg(states: np.ndarray) -> np.ndarray:
    """|heading change| [deg] from the first to the last state of ``states (M, T + 1, 4)``."""
    return np.degrees(np.abs(states[:, -1, 2] - states[:, 0, 2]))


def main() -> None:
    """Command line (module docstring)."""
    model, p = SkillVAE.load(sys.argv[1]), load_params(sys.argv[2])
    t, div = model.config.horizon, p.diversity
    print(f"T = {t} steps of {p.vehicle.dt_s} s; |heading change| over one skill [deg]")
    for v0 in (4.0, 5.0, 6.0, 8.0):
        ref = reference_set(p.vehicle, v0, t, div.steer_grid, div.steer_grid, div.accel_grid)
        ref_turn = turn_deg(ref.states)
        rows = [("reference", ref_turn)]
        for box in (1.0, 1.5, 2.0):
            z = latent_samples(model.config.latent_dim, box, 20_000, seed=0)
            rows.append((f"box {box:g}", turn_deg(decoder_skills(model, p.vehicle, v0, z)[1])))
        for name, d in rows:
            print(
                f"v0 {v0:3.0f} m/s {name:<9}: p99 {np.percentile(d, 99):5.1f}  max {d.max():5.1f}"
                f"  >30: {np.mean(d > 30):5.1%}  >45: {np.mean(d > 45):5.1%}"
            )


if __name__ == "__main__":
    main()
