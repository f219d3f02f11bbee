"""The README's campaign tables, from a report directory (the ``aggregate`` stage's
``data/report/``, or a committed campaign's ``report/``).

    python -m taec.report.readme_tables docs/measured/campaign-c4/report

Prints two Markdown tables, from ``tables/at_iterations.csv``, ``final.csv`` and
``at_wall_time.csv``:

* success and road completion at each iteration budget of the report and over the final
  window; cells with more than one seed get a ± spread (sd over seeds), the last budget
  and the final window a 95 % Wilson interval of the pooled episodes, and TaEc-RL's last
  budget is in bold;
* success and road completion at each equal-wall-time budget.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

from taec.methods.registry import method_spec

__all__ = ["tables", "main"]


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


def _f(x: str) -> str:
    return f"{float(x):.2f}"


def _budget(iterations: str) -> str:
    """``2500`` -> ``2.5k``, ``10000`` -> ``10k``."""
    k = float(iterations) / 1000
    return f"{k:g}k" if k >= 1 else f"{float(iterations):g}"


def tables(report: Path) -> tuple[str, str]:
    """(iterations table, wall-time table) as Markdown, for the report dir ``report``."""
    at = _rows(report / "tables/at_iterations.csv")
    final = {r["cell"]: r for r in _rows(report / "tables/final.csv")}
    cells: list[str] = []
    for r in at:
        done = r["cell"] in final and final[r["cell"]]["success_mean"] != ""
        if r["kind"] == "train" and done and r["cell"] not in cells:
            cells.append(r["cell"])
    budgets = sorted({r["budget"] for r in at if r["cell"] in cells}, key=float)
    head = " | ".join(f"at {_budget(b)}" for b in budgets)
    lines = [
        f"| cell | seeds | {head} | final (last evaluations) |",
        "|---|---|" + "---|" * len(budgets) + "---|",
    ]
    for c in cells:
        fin, (scenario, method) = final[c], c.split("/")
        seeds, out = int(fin["seeds"] or 0), []
        for budget in budgets:
            r = next(x for x in at if x["cell"] == c and x["budget"] == budget)
            s = _f(r["success_mean"]) + (f" ± {_f(r['success_std'])}" if seeds > 1 else "")
            if budget == budgets[-1]:
                s = f"{s} [{_f(r['success_lo'])}, {_f(r['success_hi'])}]"
                s = f"**{s}**" if method == "taec" else s
            out.append(f"{s} / {_f(r['completion_mean'])}")
        out.append(
            f"{_f(fin['success_mean'])} [{_f(fin['success_lo'])}, {_f(fin['success_hi'])}]"
            f" / {_f(fin['completion_mean'])}"
        )
        label = method_spec(method).label
        lines.append(f"| {scenario} / {label} | {seeds} | " + " | ".join(out) + " |")
    wall = _rows(report / "tables/at_wall_time.csv")
    wbudgets = sorted({r["budget"] for r in wall}, key=float)
    whead = " | ".join(f"at {float(b) / 60:.0f} min" for b in wbudgets)
    wlines = [f"| cell (success / completion) | {whead} |", "|---|" + "---|" * len(wbudgets)]
    for c in cells:
        scenario, method = c.split("/")
        out = []
        for b in wbudgets:
            r = next(x for x in wall if x["cell"] == c and x["budget"] == b)
            ok = r["success_mean"] != ""
            out.append(f"{_f(r['success_mean'])} / {_f(r['completion_mean'])}" if ok else "")
        label = method_spec(method).label
        wlines.append(f"| {scenario} / {label} | " + " | ".join(out) + " |")
    return "\n".join(lines), "\n".join(wlines)


def main(argv: list[str] | None = None) -> int:
    """Command line (module docstring); returns the exit code."""
    ap = argparse.ArgumentParser(
        prog="python -m taec.report.readme_tables", description=__doc__.splitlines()[0]
    )
    ap.add_argument("report", type=Path, help="a report directory (holds tables/)")
    a = ap.parse_args(argv)
    iterations, wall = tables(a.report)
    print(iterations, "", wall, sep="\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
