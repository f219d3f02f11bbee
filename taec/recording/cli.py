"""Find and open recorded episodes: ``python -m taec.recording`` / ``taec-recordings``.

Examples::

    taec-recordings list data/runs/highway/taec --kind eval --termination crash --last-eval
    taec-recordings open eval-it0010000-seed1000003 data/runs/highway/taec/seed0
    taec-recordings open eval-it0010000-seed1000003 data/runs --web
    taec-recordings open --web --run eval-it0010000-seed1000003 data/runs/highway/taec/seed0
    taec-recordings verify data/runs/highway/taec/seed0/recordings

``list`` reads every ``recordings/index.parquet`` under a path (a run, a cell, all of
``data/runs``); ``open`` prints the command that shows an episode, and with ``--web
--run`` starts Rerun's web viewer on 127.0.0.1 itself, prints its URL and serves until
Ctrl-C; ``verify`` reads every file back with both formats' readers.
"""

from __future__ import annotations

import argparse
import os
import shlex
import signal
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from taec.recording.index import read_index
from taec.recording.rerun import EGO_ENTITY, resave_rrd
from taec.recording.verify import (
    RecordingError,
    read_blueprint,
    read_mcap,
    read_rrd,
    rerun_executable,
)
from taec.recording.writer import BLUEPRINT_NAME

__all__ = [
    "main",
    "select",
    "open_command",
    "serve_command",
    "viewer_url",
    "start_viewer",
    "stop_viewer",
    "serve_web",
]

FOXGLOVE_LAYOUT = Path(__file__).with_name("foxglove_layout.json")
"""Foxglove layout for the MCAP files (Layouts menu -> Import from file)."""
WEB_PORT = 9090
"""Rerun's default web-viewer (HTTP) port."""
GRPC_PORT = 9876
"""Rerun's default gRPC port, which the web viewer reads the recording from."""
STOP_GRACE_S = 10.0
"""How long :func:`stop_viewer` waits after each signal before the next, harder one [s]."""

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
        return (
            f"# open in Foxglove (app or https://app.foxglove.dev): {shlex.quote(str(mcap))}"
            f"  (layout: {FOXGLOVE_LAYOUT})"
        )
    files = " ".join(shlex.quote(str(p)) for p in _recorded_files(row))
    return f"rerun --serve-web --bind 127.0.0.1 {files}" if web else f"rerun {files}"


def _recorded_files(row: pd.Series) -> list[Path]:
    """``row``'s ``.rrd``, and for a training episode (its file carries no blueprint) the
    run's ``taec.rbl`` where it exists."""
    rrd = Path(row["dir"]) / row["rrd"]
    blueprint = Path(row["dir"]) / BLUEPRINT_NAME
    return [rrd, blueprint] if row["kind"] == "train" and blueprint.exists() else [rrd]


def _has_current_blueprint(rrd: Path) -> bool:
    """Whether ``rrd`` embeds a blueprint with today's ego-following scene view."""
    try:
        blueprint = read_blueprint(rrd)
    except RecordingError:
        return False
    eyes = [c.get("EyeControls3D:tracking_entity") for c in blueprint.values()]
    return EGO_ENTITY in eyes


def _episode_files(row: pd.Series, scratch: Path) -> list[Path]:
    """The files to open ``row``'s episode with.

    Returns a training episode's ``.rrd`` with the run's ``taec.rbl`` (its file carries
    no blueprint); an evaluation or preview file as it is when it embeds the current
    blueprint, else a copy re-saved under ``scratch`` with it (and the BEV composite).
    """
    if row["kind"] == "train":
        return _recorded_files(row)
    rrd = Path(row["dir"]) / row["rrd"]
    if _has_current_blueprint(rrd):
        return [rrd]
    resaved = scratch / rrd.name
    resave_rrd(rrd, resaved)
    return [resaved]


def serve_command(
    files: Sequence[str | Path], web_port: int = WEB_PORT, grpc_port: int = GRPC_PORT
) -> list[str]:
    """Returns the argv of ``rerun --serve-web`` for ``files``, bound to 127.0.0.1.

    The ``rerun`` binary is the one beside this Python (the rerun-sdk's), else on PATH.
    """
    exe = rerun_executable()
    if exe is None:
        raise FileNotFoundError("the `rerun` command is not on PATH (it ships with rerun-sdk)")
    return [
        exe,
        "--serve-web",
        "--bind",
        "127.0.0.1",
        "--web-viewer-port",
        str(web_port),
        "--port",
        str(grpc_port),
        *map(str, files),
    ]


def viewer_url(web_port: int = WEB_PORT, grpc_port: int = GRPC_PORT) -> str:
    """Returns the web viewer's URL, pointed at the gRPC server that holds the files.

    Rerun logs the same URL with ``localhost``, which may resolve to ``::1`` while the
    server listens on 127.0.0.1 only; this one names the address.
    """
    proxy = f"rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{grpc_port}%2Fproxy"
    return f"http://127.0.0.1:{web_port}/?url={proxy}"


def start_viewer(
    files: Sequence[str | Path],
    web_port: int = WEB_PORT,
    grpc_port: int = GRPC_PORT,
    quiet: bool = False,
) -> subprocess.Popen[bytes]:
    """Start ``rerun --serve-web`` on ``files``; returns its process, in its own group.

    ``rerun`` is a Python launcher with the real binary as its child: a signal to the
    launcher alone leaves the binary serving, so :func:`stop_viewer` signals the group.
    """
    out = subprocess.DEVNULL if quiet else None
    cmd = serve_command(files, web_port, grpc_port)
    return subprocess.Popen(
        cmd, process_group=0, preexec_fn=_default_sigint, stdout=out, stderr=out
    )


def _default_sigint() -> None:
    """In the viewer's process, before exec: Ctrl-C's default action. A job started with
    ``&`` by a non-interactive shell ignores SIGINT, and an ignored signal stays ignored
    across exec, so the viewer would wait out SIGINT until :func:`stop_viewer`'s SIGTERM."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def stop_viewer(proc: subprocess.Popen[bytes], timeout_s: float = STOP_GRACE_S) -> None:
    """Stop a :func:`start_viewer` process group: SIGINT, SIGTERM, then SIGKILL, each
    given ``timeout_s``; a second Ctrl-C meanwhile escalates at once."""
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
        if proc.poll() is not None:
            return
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(timeout=timeout_s)
            return
        except (subprocess.TimeoutExpired, KeyboardInterrupt):
            continue


def serve_web(
    files: Sequence[str | Path],
    web_port: int = WEB_PORT,
    grpc_port: int = GRPC_PORT,
    stop_timeout_s: float = STOP_GRACE_S,
) -> int:
    """Run ``rerun --serve-web`` on ``files`` until it exits, Ctrl-C or SIGTERM.

    Returns the viewer's exit status, or 0 once stopped (:func:`stop_viewer`) after
    Ctrl-C (SIGINT, from a terminal or sent to this process alone) or SIGTERM.
    """
    proc = start_viewer(files, web_port, grpc_port)
    print(f"Rerun web viewer: {viewer_url(web_port, grpc_port)}  (Ctrl-C stops it)", flush=True)
    # An inherited "ignore" (a job started with `&` by a script) would make Ctrl-C and
    # SIGTERM do nothing; both become KeyboardInterrupt while the viewer runs.
    previous = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    for sig in previous:
        signal.signal(sig, _interrupt)
    try:
        return proc.wait()
    except KeyboardInterrupt:
        stop_viewer(proc, stop_timeout_s)
        return 0
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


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
    if args.run:
        if not args.web or args.foxglove:
            print("--run starts the web viewer: use it with --web", file=sys.stderr)
            return 2
        row = match.iloc[0]  # the same episode id in several runs: the first
        with tempfile.TemporaryDirectory(prefix="taec-viewer-") as scratch:
            files = _episode_files(row, Path(scratch))
            return serve_web(files, args.web_port, args.grpc_port)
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
    p.add_argument(
        "--run", action="store_true", help="with --web: start the viewer, serve until Ctrl-C"
    )
    p.add_argument("--web-port", type=int, default=WEB_PORT, help="web viewer HTTP port")
    p.add_argument("--grpc-port", type=int, default=GRPC_PORT, help="Rerun gRPC port")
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
