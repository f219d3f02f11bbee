"""The grid stage's fan-out (issue 44 §4a): the smoke profile's runs with 1 worker, then
with 2, in the same process, on fresh data roots. Prints each grid's wall time, their
ratio, and how many runs were in flight together (from the runs' ``timing.json``).

Usage: ``PYTHONPATH=. python benchmarks/grid.py [--profile smoke] [--workers 1 2]
[--seeds 0 1]`` (the smoke profile's 3 runs bound the 2-worker ratio at 2/3; ``--seeds``
gives every cell more).
Time it alone on the machine: the ratio is only fair when nothing else takes the cores.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import torch

from taec.grid import most_in_flight, run_grid
from taec.layout import DataLayout
from taec.params import Params
from taec.profiles import resolve_profile
from taec.vae.model import SkillVAE, VaeConfig

REPO = Path(__file__).resolve().parents[1]


def grid_once(params: Params, root: Path) -> tuple[float, int, int]:
    """(wall time [s], runs, most runs in flight at once) of one grid on ``root``."""
    layout = DataLayout(root)
    vaes = {(params.vae.main_horizon, params.vae.main_latent_dim)}
    vaes |= {(t, z) for t in params.ablation.horizons for z in params.ablation.latent_dims}
    for t, z in sorted(vaes):
        torch.manual_seed(0)
        path = layout.vae_model(t, z)
        path.parent.mkdir(parents=True, exist_ok=True)
        SkillVAE(VaeConfig.from_params(params, t, z)).save(path)
    t0 = time.perf_counter()
    results = run_grid(params, layout, REPO / "dvc.yaml")
    wall = time.perf_counter() - t0
    return wall, len(results), most_in_flight(results)


def main() -> None:
    """Command line (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--profile", default="smoke")
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--seeds", type=int, nargs="+", default=None, help="train and ablation")
    a = ap.parse_args()
    base = resolve_profile(a.profile, REPO / "params.yaml", REPO / "profiles")
    if a.seeds is not None:  # the smoke profile has 3 runs: 2 workers take 2/3 at best
        base["train"]["seeds"] = base["ablation"]["seeds"] = a.seeds
    walls = {}
    for w in a.workers:
        p = Params.model_validate(
            {**base, "train": {**base["train"], "executor": "local", "workers": w}}
        )
        with tempfile.TemporaryDirectory() as tmp:
            wall, n, most = grid_once(p, Path(tmp))
        walls[w] = wall
        print(f"workers {w}: {n} runs in {wall:.1f} s wall, at most {most} in flight at once")
    first = a.workers[0]
    for w in a.workers[1:]:
        print(f"wall time with {w} workers / with {first}: {walls[w] / walls[first]:.2f}")


if __name__ == "__main__":
    main()
