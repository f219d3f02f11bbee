"""DVC stage ``grid``: train every out-of-date run of every train and ablation cell at once.

``train.workers`` runs at once on this machine (null: the cores), or every run as a Ray
task on the cluster ``RAY_ADDRESS`` names. Each run leaves its result beside its
checkpoint in ``data/checkpoints/``; the ``train@*`` and ``ablation@*`` cells collect them.
Writes ``data/grid/<stage>.json`` per cell: its runs' keys, on which the cell depends
(:mod:`taec.grid`). A killed grid resumes every run from its checkpoint.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from taec.executor import ClusterUnreachable
from taec.grid import run_grid
from taec.layout import DataLayout, stage_parser
from taec.params import load_params_or_exit
from taec.plan import RateTable

DVC_YAML = Path("dvc.yaml")
"""The pipeline whose cell deps key the runs: DVC runs a stage at the repository root."""


def main(argv: list[str] | None = None) -> int:
    """Run the grid; returns the exit code (2 for invalid params or an unreachable cluster)."""
    ap = stage_parser(__doc__)
    args = ap.parse_args(argv)
    params = load_params_or_exit(args.params)
    rates = RateTable.load()
    try:
        run_grid(
            params,
            DataLayout(args.data),
            DVC_YAML,
            address=os.environ.get("RAY_ADDRESS", "local"),
            minutes=lambda run: (
                rates.run_minutes(run.cell.kind, run.spec, params)
                * (1 - run.resume_iteration / run.spec.iterations)
            ),
        )
    except ClusterUnreachable as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
