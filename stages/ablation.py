"""DVC stage ``ablation@T-z``: TaEc-RL with the skill VAE of horizon T and latent size z.

Runs on ``ablation.scenario`` (highway) for every ``ablation.seeds`` and writes
``data/ablation/T{T}_z{z}/seed{k}/`` (the layout of a ``train`` run) and
``data/summary/ablation/T{T}_z{z}/`` (mean/std metrics, seed-mean curve, PNG), collecting
the runs the ``grid`` stage trained (``data/grid/ablation@T-z.json``).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from taec.executor import ClusterUnreachable
from taec.grid import ablation_cell, cell_digest
from taec.inputs import InputError, check_zip_input, exit_on_input_error
from taec.layout import DataLayout, stage_parser
from taec.methods.experiment import run_cell
from taec.params import load_params_or_exit

DVC_YAML = Path("dvc.yaml")
"""The pipeline whose cell deps key the runs: DVC runs a stage at the repository root."""


def main(argv: list[str] | None = None) -> int:
    """Run one ablation cell; returns the exit code (2 for invalid params or arguments)."""
    ap = stage_parser(__doc__)
    ap.add_argument("--horizon", type=int, required=True, help="skill horizon T [steps]")
    ap.add_argument("--latent", type=int, required=True, help="latent size")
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
    layout = DataLayout(args.data)
    item = {"horizon": t, "latent": z}
    digest = cell_digest(DVC_YAML, "ablation", item, params.model_dump(mode="json"))
    cell = ablation_cell(params, layout, t, z, digest)
    try:
        check_zip_input(layout.vae_model(t, z), f"dvc repro vae@{t}-{z}")
    except InputError as e:
        return exit_on_input_error(e)
    try:
        run_cell(cell, params, address=os.environ.get("RAY_ADDRESS", "local"))
    except ClusterUnreachable as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
