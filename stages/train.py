"""DVC stage ``train@SCENARIO-METHOD``: one method on one scenario, every seed.

Collects the runs the ``grid`` stage trained (``data/grid/train@SCENARIO-METHOD.json``
names them) and trains any it lacks. Writes ``data/runs/SCENARIO/METHOD/seed{k}/``
(``curve.csv``, ``metrics.json``, ``timing.json``, ``model.zip``) and
``data/summary/train/SCENARIO/METHOD/`` (``metrics.json``: mean/std over seeds;
``curve.csv``: the seed-mean curve, a dvc plot; ``curve.png``). Seeds run in parallel
(``train.executor``); ``RAY_ADDRESS`` names a Ray cluster to join instead. A killed run resumes from
``data/checkpoints/train/SCENARIO/METHOD/seed{k}/``.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from taec.executor import ClusterUnreachable
from taec.grid import cell_digest, train_cell
from taec.inputs import InputError, check_zip_input, exit_on_input_error
from taec.layout import DataLayout, stage_parser
from taec.methods.experiment import run_cell
from taec.params import load_params_or_exit

DVC_YAML = Path("dvc.yaml")
"""The pipeline whose cell deps key the runs: DVC runs a stage at the repository root."""


def main(argv: list[str] | None = None) -> int:
    """Run one cell; returns the exit code (2 for invalid params or arguments)."""
    ap = stage_parser(__doc__)
    ap.add_argument("--scenario", required=True)
    ap.add_argument("--method", required=True)
    args = ap.parse_args(argv)
    params = load_params_or_exit(args.params)
    if args.scenario not in params.scenarios.names:
        print(
            f"error: --scenario {args.scenario!r} is not in"
            f" scenarios.names {params.scenarios.names}",
            file=sys.stderr,
        )
        return 2
    if args.method not in params.methods.names:
        print(
            f"error: --method {args.method!r} is not in methods.names {params.methods.names}",
            file=sys.stderr,
        )
        return 2
    layout, s, m = DataLayout(args.data), args.scenario, args.method
    t, z = params.vae.main_horizon, params.vae.main_latent_dim
    item = {"scenario": s, "method": m}
    digest = cell_digest(DVC_YAML, "train", item, params.model_dump(mode="json"))
    cell = train_cell(params, layout, s, m, digest)
    if cell.vae_path is not None:
        try:
            check_zip_input(cell.vae_path, f"dvc repro vae@{t}-{z}")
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
