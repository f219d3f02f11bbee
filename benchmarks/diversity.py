"""Benchmark: how much of the smooth feasible 1-s manoeuvre set the library and decoder span.

For each initial speed v0 in {2, 5, 8, 12} m/s, prints the size of the reference set
(:func:`taec.skills.diversity.reference_set`: linear steering, constant acceleration, within the
library's limits), the share of it covered by the library's skills that start within
``--window`` of v0 and by the decoder's skills over the RL latent box, and the share of
those library skills the decoder reproduces. Coverage: an end state within 0.5 m, 5 deg
and 0.5 m/s (:func:`taec.skills.diversity.coverage`). Writes ``diversity.json`` and a Fig. 3-style
``fig_diversity.png`` (end heading against end lateral offset) to ``--out``.

    python benchmarks/diversity.py [--params params.yaml] [--data data] [--horizon 10]
        [--latent 5] [--out benchmarks/out/diversity]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import pandas as pd
import torch

from taec.io import write_json
from taec.kinematics import Bicycle
from taec.params import load_params_or_exit
from taec.skills import diversity
from taec.skills.figures import plot_diversity
from taec.skills.library import skills_from_frame
from taec.vae.model import SkillVAE

REPO = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark, print the table, write JSON and PNG; 1 if inputs are missing."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--params", default=str(REPO / "params.yaml"))
    ap.add_argument("--data", default=str(REPO / "data"), type=Path)
    ap.add_argument("--horizon", default=10, type=int, help="skill horizon T [steps]")
    ap.add_argument("--latent", default=5, type=int, help="latent size of the VAE")
    ap.add_argument("--out", default=str(REPO / "benchmarks/out/diversity"), type=Path)
    # Defaults: params.yaml's `diversity` block, as the library and vae stages use it.
    ap.add_argument("--steer-grid", type=int, help="values of delta(0), delta(T dt)")
    ap.add_argument("--accel-grid", type=int, help="values of the acceleration")
    ap.add_argument("--decoder-samples", type=int, help="uniform z per v0")
    ap.add_argument("--window", type=float, help="library |v0 - v0_skill| [m/s]")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    params = load_params_or_exit(args.params)
    t, d = args.horizon, args.latent
    library_path = args.data / f"library/T{t}/skills.parquet"
    model_path = args.data / f"vae/T{t}_z{d}/model.pt"
    for path, stage in ((library_path, f"library@{t}"), (model_path, f"vae@{t}-{d}")):
        if not path.exists():
            print(f"error: {path} not found (run `dvc repro {stage}` first)", file=sys.stderr)
            return 1

    veh = params.vehicle
    skills = skills_from_frame(pd.read_parquet(library_path))
    if skills.horizon != t:
        print(f"error: {library_path} holds T = {skills.horizon}, not {t}", file=sys.stderr)
        return 1
    model = SkillVAE.load(model_path)
    if model.config.horizon != t or model.config.latent_dim != d:
        print(
            f"error: {model_path} is T = {model.config.horizon}, z = {model.config.latent_dim}",
            file=sys.stderr,
        )
        return 1
    if model.config.bicycle != Bicycle.from_params(veh):
        print(
            f"error: {model_path} was trained for another vehicle than params.yaml's",
            file=sys.stderr,
        )
        return 1
    box = params.methods.latent_box
    div = params.diversity.model_copy(
        update={
            k: v
            for k, v in (
                ("steer_grid", args.steer_grid),
                ("accel_grid", args.accel_grid),
                ("decoder_samples", args.decoder_samples),
                ("library_window_mps", args.window),
            )
            if v is not None
        }
    )
    t0 = time.perf_counter()
    rows, sets = diversity.diversity_rows(veh, div, skills, model, box, params.seed, progress=True)
    seconds = time.perf_counter() - t0

    print(
        f"skill diversity, T = {t} ({t * veh.dt_s:g} s), VAE z = {d}, latent box ±{box:g};"
        f" tolerance {div.tol_xy_m:g} m, {div.tol_heading_deg:g} deg, {div.tol_v_mps:g} m/s"
    )
    head = (
        f"{'v0 [m/s]':>8}  {'reference':>9}  {'library':>7}  {'lib->ref':>8}  "
        f"{'dec->ref':>8}  {'dec->lib':>8}  {'dec>a_lat':>9}  {'decOK->ref':>10}"
    )
    print(head)
    print("-" * len(head))
    for r in rows:
        print(
            f"{r['v0_mps']:8g}  {r['reference']:9d}  {r['library_skills']:7d}  "
            f"{r['library_covers_reference']:8.1%}  {r['decoder_covers_reference']:8.1%}  "
            f"{r['decoder_covers_library']:8.1%}  {r['decoder_over_lat_accel']:9.1%}  "
            f"{r['decoder_within_lat_accel_covers_reference']:10.1%}"
        )
    print(
        "lib->ref, dec->ref: share of the reference the library / the decoder covers;"
        " dec->lib: share of the library's skills the decoder reproduces;"
        f" dec>a_lat: decoded skills over |a_lat| = {veh.lat_accel_max_mps2:g} m/s^2;"
        " decOK->ref: dec->ref with only the decoded skills within that limit"
    )

    args.out.mkdir(parents=True, exist_ok=True)
    write_json(
        {
            "horizon": t,
            "latent_dim": d,
            "latent_box": box,
            "latent_sampling": f"uniform, {div.decoder_samples} per v0, seed {params.seed}",
            "library_v0_window_mps": div.library_window_mps,
            "reference_grid": {"steer": div.steer_grid, "accel": div.accel_grid},
            "lateral_accel_definition": "course (v^2 d(heading + beta)/ds), as taec.skills.compose",
            "tolerance": {
                "xy_m": div.tol_xy_m,
                "heading_deg": div.tol_heading_deg,
                "v_mps": div.tol_v_mps,
            },
            "seconds": round(seconds, 1),
            "rows": rows,
        },
        args.out / "diversity.json",
    )
    plot_diversity(rows, sets, t, args.out / "fig_diversity.png")
    print(
        f"wrote {args.out / 'diversity.json'} and {args.out / 'fig_diversity.png'}"
        f" ({seconds:.0f} s)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
