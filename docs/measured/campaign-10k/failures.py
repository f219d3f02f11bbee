"""How a run's evaluation episodes end: termination, completion and length per seed.

Reads the run's ``recordings/index.parquet`` (outside git, under the campaign root) and
prints, for the last ``--evals`` evaluations, each episode's termination, road
completion and steps, then the counts. The README's roundabout analysis came from

    python docs/measured/campaign-10k/failures.py \\
        /work/campaign/seed0/runs/roundabout/taec/seed0 --evals 3
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd


def main() -> None:
    """Print the table and the counts."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, help="a run directory with recordings/index.parquet")
    ap.add_argument("--evals", type=int, default=1, help="how many of the last evaluations")
    args = ap.parse_args()
    index = pd.read_parquet(args.run / "recordings" / "index.parquet")
    evals = index[index["kind"] == "eval"]
    last = sorted(evals["iteration"].unique())[-args.evals :]
    for it in last:
        rows = evals[evals["iteration"] == it].sort_values("episode_seed")
        print(f"iteration {it}:")
        print(
            rows[["episode_seed", "termination", "road_completion", "steps"]].to_string(index=False)
        )
        counts = rows["termination"].value_counts().to_dict()
        early = (rows.termination == "crash") & (rows.steps <= 25)
        exit_ = (rows.termination == "off_road") & rows.road_completion.between(0.79, 0.84)
        print(
            f"  counts {counts}; crashes within 25 steps: {int(early.sum())};"
            f" off-road at completion 0.79-0.84: {int(exit_.sum())}"
        )


if __name__ == "__main__":
    main()
