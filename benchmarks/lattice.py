"""Benchmark: batched vs one-at-a-time spiral solving, and the default library's cost.

Prints paths/s for the batched Newton solver and for the same solver called once per
end node, measured in this run, their ratio, and the wall seconds of the default
``generate`` + ``library@{1,10,20}`` stages run as DVC would run them (one process
each, on params.yaml, into a temporary directory).

    python benchmarks/lattice.py [--params params.yaml]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from taec.params import load_params_or_exit
from taec.skills import lattice
from taec.skills.compose import _end_node_grid

REPO = Path(__file__).resolve().parents[1]


def _best_of(fn, repeats: int) -> float:  # type: ignore[no-untyped-def]
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> int:
    """Run the benchmark and print its figures."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--params", default=str(REPO / "params.yaml"))
    ap.add_argument(
        "--serial-nodes",
        type=int,
        default=400,
        help="end nodes for the one-at-a-time baseline (it is slow)",
    )
    args = ap.parse_args()
    params = load_params_or_exit(args.params)
    lat = params.lattice
    x, y, h = _end_node_grid(params)
    n = x.size

    t_batch = _best_of(
        lambda: lattice.solve_spirals(x, y, h, lat.newton_max_iter, lat.newton_tol_m), 5
    )
    idx = np.linspace(0, n - 1, min(args.serial_nodes, n)).astype(int)
    t_one = _best_of(
        lambda: lattice.solve_spirals_one_at_a_time(
            x[idx], y[idx], h[idx], lat.newton_max_iter, lat.newton_tol_m
        ),
        2,
    )
    batched = n / t_batch
    serial = idx.size / t_one
    print(f"end nodes:            {n}")
    print(f"batched solver:       {batched:12,.0f} paths/s  ({t_batch * 1e3:.1f} ms for all)")
    print(f"one path at a time:   {serial:12,.0f} paths/s  (on {idx.size} nodes)")
    print(f"ratio:                {batched / serial:12.1f} x")

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        stages = [["stages/generate.py", "--data", str(out)]] + [
            ["stages/library.py", "--horizon", str(t), "--data", str(out)]
            for t in params.library.horizons
        ]
        total = 0.0
        for argv in stages:
            t0 = time.perf_counter()
            subprocess.run(
                [sys.executable, *argv, "--params", args.params],
                cwd=REPO,
                check=True,
                capture_output=True,
            )
            dt = time.perf_counter() - t0
            total += dt
            print(f"{' '.join(argv[:3]) if 'library' in argv[0] else argv[0]:<34} {dt:6.1f} s")
        print(f"default generate + library (all horizons): {total:.1f} s  (goal: < 60 s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
