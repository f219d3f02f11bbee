"""Print the issue-15 probe curves side by side: success, completion, crash, diagnostics.

Usage: ``python docs/measured/protocol_probe/summarize.py CURVE.csv [CURVE.csv ...]``
"""

from __future__ import annotations

import sys

import pandas as pd

COLUMNS = [
    "iteration",
    "success_rate",
    "road_completion",
    "crash_rate",
    "off_road_rate",
    "mean_decisions",
    "saturation",
    "discounted_return",
    "initial_value",
    "ent_coef",
]


def main(paths: list[str]) -> None:
    """Print each curve's evaluations (the columns above that it has), 3 decimals."""
    for path in paths:
        curve = pd.read_csv(path)
        print(f"== {path}")
        print(curve[[c for c in COLUMNS if c in curve.columns]].round(3).to_string(index=False))
        last = curve.tail(3)
        print(
            f"   last 3: success {last['success_rate'].mean():.2f},"
            f" completion {last['road_completion'].mean():.2f}"
        )


if __name__ == "__main__":
    main(sys.argv[1:])
