"""How a run's evaluation episodes fail, read from their MCAP recordings (issue 15 §1:
"recordings of failing episodes").

    python docs/measured/campaign-c4/probes/failures.py RUN_DIR [--from-iteration 8000]

RUN_DIR is a finished run's directory (``<data>/runs/<scenario>/<method>/seed<k>``, with
``recordings/index.parquet``). For each evaluation episode at or after
``--from-iteration`` it prints the outcome, where along the route it ended, and the ego's
speed [m/s] and steering [rad] over its last second, then a count by termination. The
episodes' own seeds are fixed, so the same seed at 8k, 9k and 10k is the same traffic.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

import numpy as np
from mcap.reader import make_reader

from taec.recording.index import INDEX_NAME, read_index


def ego_track(mcap: Path) -> np.ndarray:
    """Time [s], speed [m/s] and steering [rad] of every step of one recorded episode,
    ``(steps, 3)``."""
    with mcap.open("rb") as fh:
        rows = [
            (m["time_s"], m["speed_mps"], m["steer_rad"])
            for m in (
                json.loads(msg.data) for _, _, msg in make_reader(fh).iter_messages(topics=["/ego"])
            )
        ]
    return np.asarray(rows)


def main() -> None:
    """Command line (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--from-iteration", type=int, default=8000)
    ap.add_argument("--last-s", type=float, default=1.0, help="seconds before the end shown")
    a = ap.parse_args()
    rec = a.run / "recordings"
    index = read_index(rec / INDEX_NAME)
    ev = index[(index["kind"] == "eval") & (index["iteration"] >= a.from_iteration)]
    counts: Counter[str] = Counter()
    for _, r in ev.sort_values(["episode_seed", "iteration"]).iterrows():
        time_s, speed, steer = ego_track(rec / Path(r["mcap"]).name).T
        last = time_s > time_s[-1] - a.last_s + 1e-6  # the steps of the last a.last_s s
        counts[r["termination"]] += 1
        print(
            f"it {r['iteration']:>6} seed {r['episode_seed']} {r['termination']:<9}"
            f" completion {r['road_completion']:.2f} steps {r['steps']:>3}"
            f" | max speed {speed.max():4.1f} | last {a.last_s:.0f} s: speed"
            f" {speed[last].min():4.1f}-{speed[last].max():4.1f},"
            f" |steer| max {np.abs(steer[last]).max():.2f}"
        )
    print(dict(counts))


if __name__ == "__main__":
    main()
