"""Which reference manoeuvres the library misses at one initial speed (issue 14, v0 = 2 m/s).

    PYTHONPATH=. python docs/measured/diversity/misses_at_v0.py LIBRARY_T10_SKILLS.parquet [--v0 2]

Prints the library's coverage of the reference set (taec.skills.diversity, params.yaml's
``diversity`` block) and the missed share by acceleration, initial steering and end speed.
"""

from __future__ import annotations

import argparse
import math

import numpy as np
import pandas as pd

from taec.params import load_params
from taec.skills import diversity as dv
from taec.skills.library import skills_from_frame


def main() -> None:
    """Print the coverage and where the misses are."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("skills", help="a library's skills.parquet (T = 10)")
    ap.add_argument("--v0", type=float, default=2.0, help="initial speed [m/s]")
    ap.add_argument("--params", default="params.yaml")
    args = ap.parse_args()
    p = load_params(args.params)
    div = p.diversity
    ref = dv.reference_set(p.vehicle, args.v0, 10, div.steer_grid, div.steer_grid, div.accel_grid)
    skills = skills_from_frame(pd.read_parquet(args.skills))
    lib = dv.end_states_of_library(skills, [args.v0], div.library_window_mps)[args.v0]
    tol_h = math.radians(div.tol_heading_deg)
    covered = dv.covered_mask(ref.end, lib, div.tol_xy_m, tol_h, div.tol_v_mps)
    print(f"v0 {args.v0:g} m/s: {len(lib)} library skills, {len(covered)} reference manoeuvres")
    print(f"library covers {covered.mean():.1%}; missed {int((~covered).sum())}")
    df = pd.DataFrame(
        {
            "accel [m/s^2]": ref.accel,
            "|steer(0)| [rad]": np.abs(ref.steer0),
            "end speed [m/s]": ref.end[:, 3],
            "|end heading| [deg]": np.degrees(np.abs(ref.end[:, 2])),
            "missed": ~covered,
        }
    )
    bins = {
        "accel [m/s^2]": [-5.01, -3, -1, 1, 3, 5.01],
        "|steer(0)| [rad]": [-0.01, 0.2, 0.4, 0.6, 0.8],
        "end speed [m/s]": [-0.01, 2, 4, 5, 6, 7.01],
        "|end heading| [deg]": [-0.01, 10, 20, 30, 45],
    }
    for col, edges in bins.items():
        g = df.groupby(pd.cut(df[col], edges), observed=True)["missed"]
        print(g.agg(missed_share="mean", missed="sum", manoeuvres="count").to_string())


if __name__ == "__main__":
    main()
