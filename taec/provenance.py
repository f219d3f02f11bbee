"""Where a run's numbers come from: its code, its machine, and who shared the machine.

* :func:`code_provenance`: the git commit the driver ran and whether the code was dirty;
  computed on the driver (a Ray worker on another node has no checkout) and carried to
  the run in :attr:`taec.methods.run.RunSpec.provenance`.
* :func:`machine_provenance`: the CPU model and the versions of the libraries that compute
  the results, on the node that runs the run.
* :class:`ActiveRun`, :func:`other_active_runs` and :class:`SharingSampler`: a registry of
  the runs active on this machine (one file per run under :data:`ACTIVE_RUNS_DIR`), so
  that a run can say how many others shared its cores. On a 2-core VM that sharing
  changes wall times several-fold and is otherwise invisible.
"""

from __future__ import annotations

import importlib.metadata
import json
import os
import platform
import subprocess
import tempfile
import time
import uuid
from collections.abc import MutableMapping
from pathlib import Path
from typing import Any

__all__ = [
    "CODE_PATHS",
    "LIBRARIES",
    "ACTIVE_RUNS_DIR",
    "code_provenance",
    "commit_in_history",
    "machine_provenance",
    "ActiveRun",
    "other_active_runs",
    "SharingSampler",
]

CODE_PATHS = ("taec", "stages", "dvc.yaml", "pyproject.toml")
"""What computes a result, relative to the repository root: a tracked file here that
differs from the commit makes the tree dirty. ``params.yaml`` is not among them: ``dvc
exp run -S`` edits it, and DVC records the params of every run itself."""

LIBRARIES = {
    "torch": "torch",
    "stable_baselines3": "stable-baselines3",
    "highway_env": "highway-env",
}
"""Provenance key -> distribution name, for the libraries whose version changes results."""

ACTIVE_RUNS_DIR = Path(tempfile.gettempdir()) / "taec-active-runs"
"""One file per active run on this machine, named ``{pid}-{token}`` (shared by every user
of the machine's temp directory)."""


def _git(repo: Path, *args: str) -> subprocess.CompletedProcess[str] | None:
    """``git -C repo args``, or None when git is absent or cannot start."""
    try:
        return subprocess.run(
            ["git", "-C", str(repo), *args], capture_output=True, text=True, timeout=30
        )
    except (OSError, subprocess.SubprocessError):
        return None


def code_provenance(repo: Path) -> dict[str, Any]:
    """The code of the checkout at ``repo``.

    Returns:
        ``{"commit": the full sha of HEAD, "dirty": whether a tracked file under
        :data:`CODE_PATHS` differs from it (staged or not; untracked files and
        ``params.yaml`` do not count)}``; both None when ``repo`` is not a git checkout
        or git is not installed.
    """
    unknown: dict[str, Any] = {"commit": None, "dirty": None}
    top = _git(repo, "rev-parse", "--show-toplevel")
    head = _git(repo, "rev-parse", "HEAD")
    if top is None or head is None or top.returncode != 0 or head.returncode != 0:
        return unknown
    root = Path(top.stdout.strip())
    status = _git(root, "status", "--porcelain", "--untracked-files=no", "--", *CODE_PATHS)
    dirty = None if status is None or status.returncode != 0 else bool(status.stdout.strip())
    return {"commit": head.stdout.strip(), "dirty": dirty}


def commit_in_history(repo: Path, commit: str) -> bool | None:
    """Whether ``commit`` (a full or unambiguous short sha) is HEAD or an ancestor of HEAD
    in the checkout at ``repo``, so that its code can be checked out.

    Returns:
        True or False; None when that cannot be told: no git, not a checkout, or a
        shallow clone that lacks the commit (its history was not fetched).
    """
    r = _git(repo, "merge-base", "--is-ancestor", commit, "HEAD")
    if r is None:
        return None
    if r.returncode in (0, 1):  # 1: a commit of this repository, off HEAD's history
        return r.returncode == 0
    shallow = _git(repo, "rev-parse", "--is-shallow-repository")
    if shallow is None or shallow.returncode != 0:
        return None  # not a checkout
    return None if shallow.stdout.strip() == "true" else False  # absent from a full clone


def _cpu_model() -> str | None:
    """The CPU's ``model name`` from ``/proc/cpuinfo`` (Linux), else
    :func:`platform.processor`, else None."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as fh:
            for line in fh:
                key, _, value = line.partition(":")
                if key.strip() == "model name" and value.strip():
                    return " ".join(value.split())
    except OSError:
        pass
    return platform.processor() or None


def _version(distribution: str) -> str | None:
    try:
        return importlib.metadata.version(distribution)
    except importlib.metadata.PackageNotFoundError:
        return None


def machine_provenance() -> dict[str, Any]:
    """This machine and its libraries.

    Returns:
        ``{"cpu_model": str or None, "torch", "stable_baselines3", "highway_env": their
        installed versions (None if absent), "python": the interpreter's version}``.
    """
    out: dict[str, Any] = {"cpu_model": _cpu_model()}
    out.update({key: _version(dist) for key, dist in LIBRARIES.items()})
    out["python"] = platform.python_version()
    return out


class ActiveRun:
    """This run's entry in the machine's registry of active runs, from construction until
    :meth:`close` (or the end of a ``with`` block).

    The entry is a file under ``directory`` (default :data:`ACTIVE_RUNS_DIR`) named
    ``{pid}-{token}``. :attr:`entry` is None when it cannot be written (a read-only or
    another user's directory): the run goes on, its sharing unknown.
    """

    def __init__(self, label: str = "", directory: Path | None = None) -> None:
        self.directory = directory or ACTIVE_RUNS_DIR
        path = self.directory / f"{os.getpid()}-{uuid.uuid4().hex[:12]}"
        self.entry: Path | None = path
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
            try:
                self.directory.chmod(0o1777)  # every user's runs register here, as in /tmp
            except OSError:
                pass  # another user's directory: theirs to set
            payload = {"pid": os.getpid(), "label": label, "start": time.time()}
            path.write_text(json.dumps(payload))
        except OSError:
            self.entry = None

    def others(self) -> int | None:
        """How many other runs are active on this machine now
        (:func:`other_active_runs`); None when unknown."""
        if self.entry is None:
            return None
        return other_active_runs(self.entry, self.directory)

    def close(self) -> None:
        """Remove the entry: this run no longer counts as active."""
        if self.entry is not None:
            self.entry.unlink(missing_ok=True)
            self.entry = None

    def __enter__(self) -> ActiveRun:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _alive(pid: int) -> bool:
    """Whether process ``pid`` exists (on this machine), whoever owns it."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # another user's process
    except OSError:
        return False
    return True


def other_active_runs(own: Path | None, directory: Path | None = None) -> int | None:
    """How many runs other than ``own`` are active on this machine now.

    Counts the entries of :class:`ActiveRun` in ``directory`` (default
    :data:`ACTIVE_RUNS_DIR`) whose process is alive; entries of dead processes (a run
    killed with ``kill -9``) are removed. Returns None when the directory cannot be read.
    """
    where = directory or ACTIVE_RUNS_DIR
    try:
        names = [p for p in where.iterdir() if p != own]
    except OSError:
        return None
    n = 0
    for p in names:
        try:
            pid = int(p.name.split("-", 1)[0])
        except ValueError:
            continue  # not an entry
        if _alive(pid):
            n += 1
        else:
            try:
                p.unlink(missing_ok=True)
            except OSError:
                pass  # another user's stale entry in a sticky directory
    return n


class SharingSampler:
    """Samples, at each evaluation, how many other runs share the machine and its load.

    ``run`` is this run's :class:`ActiveRun` (its own entry is not counted). ``totals``
    holds the running sums and is kept by the caller across a resume (it is
    :attr:`taec.methods.checkpoint.RunState.sharing`): ``samples``, ``other_runs_sum``,
    ``other_runs_max``, ``other_runs_samples``, ``loadavg_sum``, ``loadavg_samples``.
    """

    def __init__(self, run: ActiveRun, totals: MutableMapping[str, float]) -> None:
        self.run, self.totals = run, totals

    def sample(self) -> None:
        """Add one sample: the other active runs now, and the 1-min load average."""
        t = self.totals
        t["samples"] = t.get("samples", 0) + 1
        n = self.run.others()
        if n is not None:
            t["other_runs_samples"] = t.get("other_runs_samples", 0) + 1
            t["other_runs_sum"] = t.get("other_runs_sum", 0) + n
            t["other_runs_max"] = max(t.get("other_runs_max", 0), n)
        try:
            load = os.getloadavg()[0]
        except OSError:
            return
        t["loadavg_samples"] = t.get("loadavg_samples", 0) + 1
        t["loadavg_sum"] = t.get("loadavg_sum", 0.0) + load

    def summary(self) -> dict[str, Any]:
        """``other_runs_max`` (int), ``other_runs_mean`` (other runs at an evaluation, on
        average), ``loadavg_1m_mean`` (the 1-min load average at an evaluation, on
        average; runnable processes, all users) and ``sharing_samples``; a figure is None
        when it was never measured."""
        t = self.totals
        runs, loads = t.get("other_runs_samples", 0), t.get("loadavg_samples", 0)
        return {
            "other_runs_max": int(t["other_runs_max"]) if runs else None,
            "other_runs_mean": round(t["other_runs_sum"] / runs, 3) if runs else None,
            "loadavg_1m_mean": round(t["loadavg_sum"] / loads, 3) if loads else None,
            "sharing_samples": int(t.get("samples", 0)),
        }
