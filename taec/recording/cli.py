"""Find and open recorded episodes: ``python -m taec.recording`` / ``taec-recordings``.

Examples::

    taec-recordings list data/runs/highway/taec --kind eval --termination crash --last-eval
    taec-recordings open eval-it0010000-seed1000003 data/runs/highway/taec/seed0
    taec-recordings open eval-it0010000-seed1000003 data/runs --web
    taec-recordings verify data/runs/highway/taec/seed0/recordings

``list`` reads every ``recordings/index.parquet`` under a path (a run, a cell, all of
``data/runs``); ``open`` prints the command that shows an episode (it starts nothing);
``verify`` reads every file back with both formats' readers.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from taec.recording.index import read_index
from taec.recording.verify import RecordingError, read_mcap, read_rrd
from taec.recording.writer import BLUEPRINT_NAME

__all__ = ["main", "select", "open_command"]

_LIST_COLUMNS = ["episode_id", "kind", "iteration", "seed", "termination", "return", "steps"]


def select(
    index: pd.DataFrame,
    kind: str | None = None,
    termination: str | None = None,
    last_eval: bool = False,
    iteration: int | None = None,
) -> pd.DataFrame:
    """Rows of ``index`` matching every filter given.

    ``last_eval`` keeps evaluation episodes at each run's last evaluated iteration.
    """
    df = index
    if kind:
        df = df[df["kind"] == kind]
    if termination:
        df = df[df["termination"] == termination]
    if iteration is not None:
        df = df[df["iteration"] == iteration]
    if last_eval:
        evals = index[index["kind"] == "eval"]
        last = evals.groupby("dir")["iteration"].max()
        df = df[(df["kind"] == "eval") & (df["iteration"] == df["dir"].map(last))]
    return df


def open_command(row: pd.Series, web: bool = False, foxglove: bool = False) -> str:
    """The shell command that shows the episode of ``row`` (Rerun, web Rerun or Foxglove)."""
    if foxglove:
        mcap = Path(row["dir"]) / row["mcap"]
        return f"# open in Foxglove (app or https://app.foxglove.dev): {shlex.quote(str(mcap))}"
    files = shlex.quote(str(Path(row["dir"]) / row["rrd"]))
    blueprint = Path(row["dir"]) / BLUEPRINT_NAME
    if row["kind"] == "train" and blueprint.exists():  # its file carries no blueprint
        files += " " + shlex.quote(str(blueprint))
    return f"rerun --serve-web --bind 127.0.0.1 {files}" if web else f"rerun {files}"


def _list(args: argparse.Namespace) -> int:
    df = select(read_index(args.path), args.kind, args.termination, args.last_eval, args.iteration)
    if df.empty:
        print("no episodes match")
        return 1
    cols = ["scenario", "method", *_LIST_COLUMNS, "road_completion"]
    with pd.option_context("display.max_rows", args.limit, "display.width", 200):
        print(df[cols].head(args.limit).to_string(index=False))
    print(f"{len(df)} episode(s)")
    return 0


def _open(args: argparse.Namespace) -> int:
    df = read_index(args.path)
    match = df[df["episode_id"] == args.episode]
    if match.empty:
        print(f"no episode {args.episode!r} under {args.path}", file=sys.stderr)
        return 1
    for _, row in match.iterrows():
        print(open_command(row, web=args.web, foxglove=args.foxglove))
    return 0


def _verify(args: argparse.Namespace) -> int:
    df = read_index(args.path)
    bad = 0
    for _, row in df.iterrows():
        try:
            if row["mcap"]:
                m = read_mcap(Path(row["dir"]) / row["mcap"])
                if m.messages["/scene"] != row["steps"] + 1:
                    raise RecordingError(f"{row['mcap']}: {m.messages['/scene']} scene messages")
            if row["rrd"]:
                r = read_rrd(Path(row["dir"]) / row["rrd"])
                if r.rows["/world/ego"] != row["steps"] + 1:
                    raise RecordingError(f"{row['rrd']}: {r.rows['/world/ego']} ego rows")
        except RecordingError as e:
            bad += 1
            print(f"BAD {e}")
    print(f"{len(df) - bad} of {len(df)} episode(s) verified")
    return 1 if bad else 0


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point; returns the exit status."""
    parser = argparse.ArgumentParser(prog="taec-recordings", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("list", help="list recorded episodes")
    p.add_argument("path", nargs="?", default="data/runs", help="a run, a cell or data/runs")
    p.add_argument("--kind", choices=["eval", "train", "preview"])
    p.add_argument("--termination", choices=["success", "crash", "off_road", "timeout", "none"])
    p.add_argument("--last-eval", action="store_true", help="only each run's last evaluation")
    p.add_argument("--iteration", type=int)
    p.add_argument("--limit", type=int, default=50, help="rows to print")
    p.set_defaults(func=_list)
    p = sub.add_parser("open", help="print the command that opens an episode")
    p.add_argument("episode", help="an episode_id from `list`")
    p.add_argument("path", nargs="?", default="data/runs")
    p.add_argument("--web", action="store_true", help="the web viewer, bound to 127.0.0.1")
    p.add_argument("--foxglove", action="store_true", help="the MCAP file for Foxglove")
    p.set_defaults(func=_open)
    p = sub.add_parser("verify", help="read every recording back, both formats")
    p.add_argument("path", nargs="?", default="data/runs")
    p.set_defaults(func=_verify)
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except FileNotFoundError as e:
        print(e, file=sys.stderr)
        return 2
