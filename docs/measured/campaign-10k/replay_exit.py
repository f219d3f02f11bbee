"""Replay a trained TaEc-RL model on evaluation seeds and show how each episode ends.

For each seed: the termination, the last steps (step, x, y, heading, speed, lane,
route progress, distance to the route), and, for an off-road end, each footprint
point's distance to the route and how far it lies outside the nearest lane edge. The
README's roundabout analysis (seed 1000000's front corner 0.56 m outside the exit lane)
came from

    PYTHONPATH=. python docs/measured/campaign-10k/replay_exit.py \\
        --run /work/campaign/seed0/runs/roundabout/taec/seed0 \\
        --vae /work/campaign/seed0/vae/T10_z5/model.pt --seeds 1000000 1000001 1000013
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from taec.envs.scenarios import make_scenario
from taec.methods.agents import method_env
from taec.methods.sac_shared import SharedFeaturesSAC
from taec.params import load_params
from taec.vae.model import SkillVAE

HERE = Path(__file__).resolve().parent


def main() -> None:
    """Replay and print."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", type=Path, required=True, help="a run directory with model.zip")
    ap.add_argument("--vae", type=Path, required=True)
    ap.add_argument("--scenario", default="roundabout")
    ap.add_argument("--params", type=Path, default=HERE / "params.yaml")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1_000_000])
    args = ap.parse_args()
    torch.set_num_threads(1)
    p = load_params(args.params)
    model = SharedFeaturesSAC.load(args.run / "model.zip", device="cpu")
    base = make_scenario(args.scenario, p)
    env = method_env("taec", base, SkillVAE.load(args.vae), p)
    sc = base.unwrapped
    for seed in args.seeds:
        obs, _ = env.reset(seed=seed)
        trail = []
        while True:
            obs, _, term, trunc, info = env.step(model.predict(obs, deterministic=True)[0])
            e = sc.ego
            trail.append(
                (
                    sc.steps,
                    *np.round(e.position, 1),
                    round(float(e.heading), 2),
                    round(float(e.speed), 1),
                    e.lane_index,
                    round(sc.tracker.progress_m, 1),
                    round(sc.tracker.lateral_m, 2),
                )
            )
            if term or trunc:
                break
        print(f"seed {seed}: {info.get('termination')}; route {sc.route.lanes}")
        for row in trail[-4:]:
            print("   ", row)
        if info.get("termination") == "off_road":
            pts = sc.footprint()
            d = sc.route.distance(pts, sc.tracker.progress_m - 10.0, sc.tracker.progress_m + 10.0)
            for q, dq in zip(pts, d, strict=True):
                edge = min(
                    abs(ln.local_coordinates(q)[1]) - ln.width_at(ln.local_coordinates(q)[0]) / 2
                    for ln in sc._all_lanes
                )
                print(
                    f"    point {np.round(q, 2)}: {dq:.2f} m from the route,"
                    f" {edge:+.2f} m beyond the nearest lane edge"
                )


if __name__ == "__main__":
    main()
