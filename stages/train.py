"""DVC stage ``train@SCENARIO-METHOD``: one method on one scenario, every seed.

Writes ``data/runs/SCENARIO/METHOD/seed{k}/`` (``curve.csv``, ``metrics.json``,
``timing.json``, ``model.zip``) and ``data/summary/train/SCENARIO/METHOD/``
(``metrics.json``: mean/std over seeds; ``curve.csv``: the seed-mean curve, a dvc plot;
``curve.png``). Seeds run in parallel through Ray (``train.executor``); ``RAY_ADDRESS``
names a cluster to join instead of a local one. A killed run resumes from
``data/checkpoints/train/SCENARIO/METHOD/seed{k}/``.
"""

from __future__ import annotations

import os
import sys

from taec.executor import ClusterUnreachable
from taec.inputs import InputError, check_zip_input, exit_on_input_error
from taec.layout import DataLayout, stage_parser
from taec.methods.experiment import Cell, run_cell
from taec.methods.registry import method_spec
from taec.params import load_params_or_exit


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
    cell = Cell(
        scenario=s,
        method=m,
        seeds=tuple(params.train.seeds),
        iterations=params.train.iterations,
        run_dir=layout.runs(s, m),
        summary_dir=layout.train_summary(s, m),
        checkpoint_root=layout.train_checkpoints(s, m),
        storage_key=layout.train_checkpoints(s, m).relative_to(layout.root).as_posix(),
        vae_path=layout.vae_model(t, z) if method_spec(m).needs_vae else None,
    )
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
