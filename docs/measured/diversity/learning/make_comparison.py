"""Tabulate and plot the issue-14 learning comparison from the runs' curves.

    python docs/measured/diversity/learning/make_comparison.py SPACE:SEED=PATTERN ...

Each PATTERN is the path of one run's ``curve.csv`` with ``{scenario}`` in it, e.g.
``/work/exp/new0/runs/{scenario}/taec/seed0/curve.csv`` (a run's output under the
``--data`` root of ``stages/train.py``). The curves are copied here as
``SCENARIO_taec_SPACE_space_seed{k}_curve.csv``; ``comparison.csv`` (one row per run)
and ``comparison.png`` are written next to this file.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import pandas as pd

from taec.figures import plt, save_figure

HERE = Path(__file__).resolve().parent
SCENARIOS = ("roundabout", "intersection")


def main(runs: dict[tuple[str, int], str]) -> None:
    """Copy the curves, write comparison.csv (one row per run) and comparison.png."""
    rows, curves = [], {}
    for (space, seed), pattern in sorted(runs.items()):
        for sc in SCENARIOS:
            src = Path(pattern.format(scenario=sc))
            dst = HERE / f"{sc}_taec_{space}_space_seed{seed}_curve.csv"
            shutil.copyfile(src, dst)
            c = pd.read_csv(dst)
            curves[(sc, space, seed)] = c
            last = c.iloc[-1]
            rows.append(
                {
                    "scenario": sc,
                    "space": space,
                    "seed": seed,
                    "iterations": int(last["iteration"]),
                    "success_5k": float(last["success_rate"]),
                    "completion_5k": round(float(last["road_completion"]), 3),
                    "best_success": float(c["success_rate"].max()),
                    "mean_success_last3": round(float(c["success_rate"].tail(3).mean()), 3),
                    "wall_time_s": float(last["wall_time_s"]),
                }
            )
    table = pd.DataFrame(rows)
    table.to_csv(HERE / "comparison.csv", index=False)
    print(table.to_string(index=False))
    fig, axes = plt.subplots(2, 2, figsize=(10, 6.5), sharex=True)
    colours = {"current": "tab:blue", "new": "tab:red"}
    for j, sc in enumerate(SCENARIOS):
        for i, (col, label) in enumerate(
            (("success_rate", "success rate"), ("road_completion", "road completion"))
        ):
            ax = axes[i, j]
            for (s, space, seed), c in curves.items():
                if s != sc:
                    continue
                ax.plot(
                    c["iteration"],
                    c[col],
                    color=colours[space],
                    ls="-" if seed == 0 else "--",
                    label=f"{space} space, seed {seed}",
                )
            ax.set_title(f"{sc}: {label}", fontsize=9)
            ax.set_ylim(-0.03, 1.03)
            ax.grid(alpha=0.3)
            if i == 1:
                ax.set_xlabel("gradient steps")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("TaEc-RL, current against new skill space (10 evaluation episodes per point)")
    save_figure(fig, HERE / "comparison.png")


if __name__ == "__main__":
    runs = {}
    for arg in sys.argv[1:]:
        key, pattern = arg.split("=", 1)
        space, seed = key.split(":")
        runs[(space, int(seed))] = pattern
    main(runs)
