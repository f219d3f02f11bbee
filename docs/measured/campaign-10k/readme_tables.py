"""The README's campaign tables, from a campaign's report (``campaign.py report``).

    python docs/measured/campaign-10k/readme_tables.py --results docs/measured/campaign-c4

Prints two Markdown tables, from ``report/tables/at_iterations.csv``, ``final.csv`` and
``at_wall_time.csv``.

The first gives success and road completion at 2.5k, 5k and 10k iterations, and over the
final window. Cells with more than one seed get a ± spread. The 10k column and the final
window get a 95 % Wilson interval. TaEc-RL's 10k entry is in bold.

The second gives success and road completion at each equal-wall-time budget.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

LABELS = {
    "taec": "TaEc-RL",
    "flat_taec": "Flat TaEc-RL",
    "sac": "SAC",
    "sac_constant": "SAC-constant",
    "ppo": "PPO",
}


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


def _f(x: str) -> str:
    return f"{float(x):.2f}"


def tables(report: Path) -> tuple[str, str]:
    """(iterations table, wall-time table) as Markdown, for the report dir ``report``."""
    at = _rows(report / "tables/at_iterations.csv")
    final = {r["cell"]: r for r in _rows(report / "tables/final.csv")}
    cells: list[str] = []
    for r in at:
        done = r["cell"] in final and final[r["cell"]]["success_mean"] != ""
        if r["kind"] == "train" and done and r["cell"] not in cells:
            cells.append(r["cell"])
    lines = [
        "| cell | seeds | at 2.5k | at 5k | at 10k | final (last 3 evaluations) |",
        "|---|---|---|---|---|---|",
    ]
    for c in cells:
        fin, (scenario, method) = final[c], c.split("/")
        seeds, out = int(fin["seeds"] or 0), []
        for budget in ("2500", "5000", "10000"):
            r = next(x for x in at if x["cell"] == c and x["budget"] == budget)
            s = _f(r["success_mean"]) + (f" ± {_f(r['success_std'])}" if seeds > 1 else "")
            if budget == "10000":
                s = f"{s} [{_f(r['success_lo'])}, {_f(r['success_hi'])}]"
                s = f"**{s}**" if method == "taec" else s
            out.append(f"{s} / {_f(r['completion_mean'])}")
        out.append(
            f"{_f(fin['success_mean'])} [{_f(fin['success_lo'])}, {_f(fin['success_hi'])}]"
            f" / {_f(fin['completion_mean'])}"
        )
        lines.append(f"| {scenario} / {LABELS[method]} | {seeds} | " + " | ".join(out) + " |")
    wall = _rows(report / "tables/at_wall_time.csv")
    budgets = sorted({r["budget"] for r in wall}, key=float)
    head = " | ".join(f"at {float(b) / 60:.0f} min" for b in budgets)
    wlines = [f"| cell (success / completion) | {head} |", "|---|" + "---|" * len(budgets)]
    for c in cells:
        scenario, method = c.split("/")
        out = []
        for b in budgets:
            r = next(x for x in wall if x["cell"] == c and x["budget"] == b)
            ok = r["success_mean"] != ""
            out.append(f"{_f(r['success_mean'])} / {_f(r['completion_mean'])}" if ok else "")
        wlines.append(f"| {scenario} / {LABELS[method]} | " + " | ".join(out) + " |")
    return "\n".join(lines), "\n".join(wlines)


def main() -> None:
    """Command line (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--results", type=Path, required=True, help="a campaign's results dir")
    a = ap.parse_args()
    iterations, wall = tables(a.results / "report")
    print(iterations, "", wall, sep="\n")


if __name__ == "__main__":
    main()
