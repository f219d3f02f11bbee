"""Tabulate and plot the issue-14 learning comparison from the runs' curves.

    python docs/measured/diversity/learning/make_comparison.py [--out DIR] [--upto N] \\
        [SCENARIO/]SPACE:SEED=PATTERN ...

Each PATTERN is the path of one run's ``curve.csv`` with ``{scenario}`` in it (or, with
``SCENARIO/`` before the key, of that scenario's run alone), e.g.
``/work/exp/new0/runs/{scenario}/taec/seed0/curve.csv`` (a run's output under the
``--data`` root of ``stages/train.py``), or of a run's checkpoint ``state.json``, whose
``curve`` is the curve so far (a run stopped at its checkpoint). ``--upto`` keeps the
evaluations up to that iteration. The curves are copied to ``--out`` (default: this
folder) as ``SCENARIO_taec_SPACE_space_seed{k}_curve.csv``; ``comparison.csv`` (one row
per run) and ``comparison.png`` are written beside them.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pandas as pd

from taec.figures import plt, save_figure

HERE = Path(__file__).resolve().parent
SCENARIOS = ("roundabout", "intersection")
COLOURS = ("tab:blue", "tab:red", "tab:green", "tab:purple")


def _curve(src: Path, upto: int | None) -> pd.DataFrame:
    """A run's curve from its ``curve.csv`` or checkpoint ``state.json``."""
    if src.suffix == ".json":
        c = pd.DataFrame(json.loads(src.read_text())["curve"])
    else:
        c = pd.read_csv(src)
    return c if upto is None else c[c["iteration"] <= upto].reset_index(drop=True)


def main(runs: list[tuple[str | None, str, int, str]], out: Path, upto: int | None) -> None:
    """Copy the curves of ``(scenario or None for both, space, seed, pattern)``, write
    comparison.csv (one row per run) and comparison.png."""
    rows, curves = [], {}
    spaces = list(dict.fromkeys(space for _, space, _, _ in runs))
    todo = sorted(
        ((sc, space, seed, pattern) for only, space, seed, pattern in runs for sc in SCENARIOS
         if only in (None, sc)),
        key=lambda r: (spaces.index(r[1]), r[2], SCENARIOS.index(r[0])),
    )  # fmt: skip
    for sc, space, seed, pattern in todo:
        c = _curve(Path(pattern.format(scenario=sc)), upto)
        c.to_csv(out / f"{sc}_taec_{space}_space_seed{seed}_curve.csv", index=False)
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
    table.to_csv(out / "comparison.csv", index=False)
    print(table.to_string(index=False))
    colours = dict(zip(spaces, COLOURS, strict=False))
    fig, axes = plt.subplots(2, 2, figsize=(10, 6.5), sharex=True)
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
    fig.suptitle("TaEc-RL: " + " against ".join(f"{s} space" for s in spaces))
    save_figure(fig, out / "comparison.png")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=HERE)
    ap.add_argument("--upto", type=int, default=None)
    ap.add_argument("runs", nargs="+", metavar="SPACE:SEED=PATTERN")
    a = ap.parse_args()
    runs = []
    for arg in a.runs:
        key, pattern = arg.split("=", 1)
        scenario, _, key = key.rpartition("/")
        space, seed = key.split(":")
        runs.append((scenario or None, space, int(seed), pattern))
    a.out.mkdir(parents=True, exist_ok=True)
    main(runs, a.out, a.upto)
