"""How fast the decoded skills can drive straight on, by VAE (issue 15 §1: ablation T20_z10
seed 0 times out on the highway at 0.95-1.00 of the route, with no crash).

    python docs/measured/campaign-c4/probes/speed_reach.py PARAMS_YAML MODEL_PT [MODEL_PT ...]

The highway needs 250 m in 30 s, 8.3 m/s on average. For each VAE, this decodes 20,000
uniform latents over [-box, box]^d for box 1 (the campaign's), 1.5 and 2
(:func:`latent_samples`) at each initial speed and
integrates them with the vehicle's bicycle (:func:`decoder_skills`). Among the skills that
stay in their lane (|y| at the end below 0.5 m, |heading| below 3 deg), it prints:
- the fastest mean speed over the skill's T steps [m/s];
- the highest end speed [m/s];
- the share of such lane-keeping skills, and the share of them averaging at least
  9.5 m/s.
The reference set (every steering ramp and acceleration the vehicle can drive,
:func:`reference_set`) is printed at the same speeds for comparison.

Random latents in 10 dimensions are sparse, so a second part asks the encoder directly:
it encodes straight cruises of T steps (8 -> 8, 9 -> 9, 10 -> 10 and 8 -> 10 m/s at
constant acceleration), and prints the posterior mean's largest |z| component and the
mean speed [m/s] that the decoder drives from that mean, and from it clipped to the box.
"""

from __future__ import annotations

import sys

import numpy as np
import torch

from taec.params import Params, load_params
from taec.skills.diversity import decoder_skills, latent_samples, reference_set
from taec.vae.model import SkillVAE

LANE_Y_M, LANE_HEADING_DEG, FAST_MPS = 0.5, 3.0, 9.5
BOXES = (1.0, 1.5, 2.0)  # the campaign's latent_box is 1; the wider boxes ask what it cuts off


def straight_speeds(states: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray, float]:
    """Mean and end speed [m/s] of the lane-keeping skills among ``states (M, T + 1, 4)``,
    and their share of all M."""
    keep = (np.abs(states[:, -1, 1]) < LANE_Y_M) & (
        np.degrees(np.abs(states[:, -1, 2])) < LANE_HEADING_DEG
    )
    s = states[keep]
    mean = s[:, -1, 0] / (dt_s * (s.shape[1] - 1))  # x travelled / skill duration
    return mean, s[:, -1, 3], float(keep.mean())


def line(name: str, states: np.ndarray, dt_s: float) -> str:
    """One printed row for ``states (M, T + 1, 4)``."""
    mean, end, share = straight_speeds(states, dt_s)
    if mean.size == 0:
        return f"{name:<26}: no lane-keeping skill"
    return (
        f"{name:<26}: fastest mean {mean.max():5.2f}  end {end.max():5.2f} m/s"
        f" | lane-keeping {share:6.1%}, of them >= {FAST_MPS} m/s: {np.mean(mean >= FAST_MPS):6.1%}"
    )


def cruise(v0: float, v1: float, horizon: int, dt_s: float) -> np.ndarray:
    """A straight skill from ``v0`` to ``v1`` [m/s] at constant acceleration:
    states ``(T + 1, 4)`` in its ego frame."""
    t = np.arange(horizon + 1) * dt_s
    accel = (v1 - v0) / (horizon * dt_s)
    out = np.zeros((horizon + 1, 4))
    out[:, 0] = v0 * t + 0.5 * accel * t**2
    out[:, 3] = v0 + accel * t
    return out


def encoded_cruises(model: SkillVAE, p: Params, box: float) -> list[str]:
    """One printed row per cruise (module docstring, second part)."""
    dt, t = p.vehicle.dt_s, model.config.horizon
    rows = []
    for v0, v1 in ((8.0, 8.0), (9.0, 9.0), (10.0, 10.0), (8.0, 10.0)):
        states = torch.as_tensor(cruise(v0, v1, t, dt)[None], dtype=torch.float32)
        with torch.no_grad():
            mu = model.encode(states)[0].numpy()
        speeds = [
            decoder_skills(model, p.vehicle, v0, z)[1][0, -1, 0] / (t * dt)
            for z in (mu, np.clip(mu, -box, box))
        ]
        rows.append(
            f"  cruise {v0:g} -> {v1:g} m/s (mean {(v0 + v1) / 2:.1f}):"
            f" max |mu| {np.abs(mu).max():4.2f},"
            f" decoded mean speed {speeds[0]:5.2f}, clipped to box {box:g}: {speeds[1]:5.2f} m/s"
        )
    return rows


def main() -> None:
    """Command line (module docstring)."""
    p = load_params(sys.argv[1])
    models = [(path, SkillVAE.load(path)) for path in sys.argv[2:]]
    dt, div = p.vehicle.dt_s, p.diversity
    for v0 in (6.0, 8.0, 9.0, 10.0):
        print(f"== v0 {v0:g} m/s")
        for t in sorted({m.config.horizon for _, m in models}):
            ref = reference_set(p.vehicle, v0, t, div.steer_grid, div.steer_grid, div.accel_grid)
            print(line(f"reference T{t}", ref.states, dt))
        for _, m in models:
            for box in BOXES:
                z = latent_samples(m.config.latent_dim, box, 20_000, seed=0)
                states = decoder_skills(m, p.vehicle, v0, z)[1]
                print(line(f"T{m.config.horizon}_z{m.config.latent_dim} box {box:g}", states, dt))
    print("== encoded straight cruises")
    for _, m in models:
        print(f"T{m.config.horizon}_z{m.config.latent_dim}")
        print("\n".join(encoded_cruises(m, p, p.methods.latent_box)))


if __name__ == "__main__":
    main()
