"""DVC stage ``generate``: lattice paths x speed profiles -> ``data/raw/``.

Writes ``trajectories.parquet`` (long format: traj_id, step, t, x, y, heading, course,
v, s, path_id), ``end_nodes.parquet`` (every end node and its solver status) and
``summary.json`` (counts per reason kept or dropped, solver iterations, seconds).
"""

from __future__ import annotations

import time

import numpy as np

from taec.io import staged_dir, write_json, write_parquet
from taec.layout import DataLayout, stage_parser
from taec.params import load_params_or_exit
from taec.skills.compose import generate_raw, write_raw_parquet


def main(argv: list[str] | None = None) -> int:
    """Run the stage; returns the exit code (2 for invalid params)."""
    args = stage_parser(__doc__).parse_args(argv)
    params = load_params_or_exit(args.params)
    out = DataLayout(args.data).raw

    t0 = time.perf_counter()
    raw = generate_raw(params, dtype=np.float32)  # the floats the table stores
    with staged_dir(out) as tmp:
        t_w = time.perf_counter()
        write_raw_parquet(raw, tmp / "trajectories.parquet")  # write_parquet's bytes
        assert raw.end_nodes is not None
        write_parquet(raw.end_nodes, tmp / "end_nodes.parquet")
        summary = dict(raw.summary)
        summary["seconds"] = dict(summary["seconds"])
        summary["seconds"]["write"] = round(time.perf_counter() - t_w, 3)
        summary["seconds"]["total"] = round(time.perf_counter() - t0, 3)
        write_json(summary, tmp / "summary.json")
    s = raw.summary
    print(
        f"generate: {s['trajectories']} trajectories from {s['end_nodes']['kept']} paths x "
        f"{s['profiles']['kept']} profiles; {s['end_nodes']['not_converged']} end nodes did "
        f"not converge; {summary['seconds']['total']:.1f} s -> {out}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
