"""DVC stage ``ablation@T-z``: TaEc-RL with the skill VAE of horizon T and latent size z.

Runs on ``ablation.scenario`` (highway) for every ``ablation.seeds`` and writes
``data/ablation/T{T}_z{z}/seed{k}/`` (the layout of a ``train`` run) and
``data/summary/ablation/T{T}_z{z}/`` (mean/std metrics, seed-mean curve, PNG).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from taec.inputs import InputError, check_zip_input, exit_on_input_error
from taec.methods.experiment import Cell, run_cell
from taec.params import load_params_or_exit


def main(argv: list[str] | None = None) -> int:
    """Run one ablation cell; returns the exit code (2 for invalid params or arguments)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--horizon", type=int, required=True, help="skill horizon T [steps]")
    ap.add_argument("--latent", type=int, required=True, help="latent size")
    ap.add_argument("--params", default="params.yaml")
    ap.add_argument("--data", default=Path("data"), type=Path, help="root of data/ paths")
    args = ap.parse_args(argv)
    params = load_params_or_exit(args.params)
    ab, t, z = params.ablation, args.horizon, args.latent
    if t not in ab.horizons or z not in ab.latent_dims:
        print(
            f"error: (--horizon {t}, --latent {z}) is not in ablation.horizons {ab.horizons}"
            f" x ablation.latent_dims {ab.latent_dims}",
            file=sys.stderr,
        )
        return 2
    name, d = f"T{t}_z{z}", args.data
    cell = Cell(
        scenario=ab.scenario,
        method="taec",
        seeds=tuple(ab.seeds),
        iterations=ab.iterations,
        run_dir=d / "ablation" / name,
        summary_dir=d / "summary" / "ablation" / name,
        checkpoint_root=d / "checkpoints" / "ablation" / name,
        vae_path=d / "vae" / name / "model.pt",
        label=f"ablation {ab.scenario} taec {name}",
    )
    try:
        check_zip_input(d / "vae" / name / "model.pt", f"dvc repro vae@{t}-{z}")
    except InputError as e:
        return exit_on_input_error(e)
    run_cell(cell, params, address=os.environ.get("RAY_ADDRESS", "local"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
