"""DVC stage ``aggregate``: every train and ablation run -> ``data/report/``.

Writes ``REPORT.md`` (the paper's claims checked, tables, figures), ``tables/`` (CSV and
Markdown), ``figures/`` (Fig. 3, 7, 9, 10 as PNG), ``plots/`` (seed-mean curves for the
top-level ``plots:`` of dvc.yaml) and ``summary.json`` (DVC metrics). Missing or partial
runs are listed by name on stdout and in the report; the directory is swapped in whole.
"""

from __future__ import annotations

from pathlib import Path

from taec.io import staged_dir
from taec.layout import DataLayout, stage_parser
from taec.params import load_params_or_exit
from taec.report import build_report


def main(argv: list[str] | None = None) -> int:
    """Build the report; returns the exit code (2 for invalid params)."""
    ap = stage_parser(__doc__)
    ap.add_argument("--out", default=None, type=Path, help="default: DATA/report")
    args = ap.parse_args(argv)
    params = load_params_or_exit(args.params)
    out = args.out or DataLayout(args.data).report
    with staged_dir(out) as tmp:
        summary = build_report(params, args.data, tmp)
    for line in summary["problems"]:
        print(f"warning: {line}")
    c, r = summary["claims"], summary["runs"]
    print(
        f"aggregate: {r['complete']} complete, {r['partial']} partial, {r['missing']} missing"
        f" runs; claims: {c['reproduced']} reproduced, {c['partly']} partly,"
        f" {c['not_reproduced']} not reproduced, {c['untested']} untested -> {out}/REPORT.md"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
