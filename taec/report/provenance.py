"""Where each run of the report comes from: its code, its machine, who shared the machine.

A run written since provenance was recorded says it in its ``timing.json``
(``provenance``: commit, dirty, library versions, CPU model; ``other_runs_max``,
``other_runs_mean``, ``loadavg_1m_mean``; :mod:`taec.methods.run`). For older runs a
campaign's ledger beside them, ``jobs.csv`` (``job, commit, start, wall_s, workers``) and
``adopted.csv`` (runs copied from another campaign, with their source's commit), gives
the commit, and ``workers`` > 1 says that other runs shared the machine (``workers`` is
the runner's own count: a second runner beside it is not counted).

A commit's code is *recorded* when the commit is in the history of this checkout's HEAD
and the run's tree was clean. It is *not recorded* when the commit is absent from that
history or listed in ``unrecorded_commits.yaml`` beside the runs (commit -> why), and
*unknown* when no commit was recorded or git cannot tell (no git, a shallow clone).
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pandas as pd
import yaml

from taec.provenance import commit_in_history
from taec.report.runs import CellRuns

__all__ = [
    "UNRECORDED_FILE",
    "LEDGERS",
    "NOT_RECORDED",
    "load_unrecorded",
    "load_ledger",
    "run_provenance",
    "sharing_flags",
    "sharing_note",
    "label",
    "SHARED_FLAG",
    "UNKNOWN_SHARING_FLAG",
]

UNRECORDED_FILE = "unrecorded_commits.yaml"
"""Beside the runs: commit -> one line saying why its code is not in the repository."""
LEDGERS = ("adopted.csv", "jobs.csv")
"""A campaign's ledgers beside its runs, read in this order (a later row of a job wins)."""
NOT_RECORDED = "code not recorded"
SHARED_FLAG = "†"
"""Marks a cell of which at least one seed ran while other runs shared the machine."""
UNKNOWN_SHARING_FLAG = "?"
"""Marks a cell (none of its seeds known to have shared) with a seed whose sharing is
not recorded."""

COLUMNS = (
    "kind",
    "cell",
    "seed",
    "commit",
    "dirty",
    "code",
    "torch",
    "stable_baselines3",
    "highway_env",
    "cpu_model",
    "other_runs_max",
    "other_runs_mean",
    "loadavg_1m_mean",
    "cpu_time_s",
    "provenance_from",
)
"""The columns of :func:`run_provenance`."""


def load_unrecorded(data: Path) -> dict[str, str]:
    """``data/unrecorded_commits.yaml`` as commit -> reason (empty when absent)."""
    path = data / UNRECORDED_FILE
    if not path.is_file():
        return {}
    doc = yaml.safe_load(path.read_text()) or {}
    if not isinstance(doc, dict):
        raise ValueError(f"{path}: expected a mapping of commit -> reason")
    return {str(k): str(v) for k, v in doc.items()}


def load_ledger(data: Path) -> dict[str, dict[str, str]]:
    """The campaign ledgers (:data:`LEDGERS`) beside the runs under ``data``: job (e.g.
    ``train/highway/taec/seed0``, ``ablation/T10_z5/seed1``) -> its row plus
    ``ledger`` (the file's name). Empty when there are none."""
    out: dict[str, dict[str, str]] = {}
    for name in LEDGERS:
        path = data / name
        if not path.is_file():
            continue
        with path.open(newline="") as fh:
            for row in csv.DictReader(fh):
                if row.get("job"):
                    out[row["job"]] = {**row, "ledger": name}
    return out


def _job(runs: CellRuns, seed: int) -> str:
    """The run's name in a ledger: ``train/S/M/seed{k}`` or ``ablation/T{T}_z{z}/seed{k}``."""
    s = runs.spec
    cell = f"train/{s.scenario}/{s.method}" if s.kind == "train" else f"ablation/{s.name}"
    return f"{cell}/seed{seed}"


def _read_json(path: Path) -> dict[str, Any]:
    if not path.is_file():
        return {}
    doc = json.loads(path.read_text())
    return doc if isinstance(doc, dict) else {}


def _listed(commit: str, unrecorded: dict[str, str]) -> bool:
    """Whether ``commit`` is one of ``unrecorded``'s, either written short."""
    return any(commit.startswith(c) or c.startswith(commit) for c in unrecorded)


def _int_or_none(value: Any) -> int | None:
    try:
        return int(value)
    except (TypeError, ValueError):
        return None


class _History:
    """Memoised :func:`taec.provenance.commit_in_history` of one checkout."""

    def __init__(self, repo: Path) -> None:
        self.repo = repo
        self.seen: dict[str, bool | None] = {}

    def __call__(self, commit: str) -> bool | None:
        if commit not in self.seen:
            self.seen[commit] = commit_in_history(self.repo, commit)
        return self.seen[commit]


def _code(commit: str | None, dirty: Any, unrecorded: dict[str, str], history: _History) -> str:
    if not commit:
        return "unknown"
    if _listed(commit, unrecorded) or history(commit) is False:
        return NOT_RECORDED
    if history(commit) is None:
        return "unknown"
    if dirty is None:
        return "recorded, tree unknown"  # a ledger's commit: whether it was clean is unsaid
    return f"{NOT_RECORDED} (dirty tree)" if dirty else "recorded"


def run_provenance(cells: Sequence[CellRuns], data: Path, repo: Path) -> pd.DataFrame:
    """One row per loaded seed of ``cells``: where its result comes from.

    Args:
        cells: the report's cells (their seeds' directories hold ``timing.json``).
        data: the data root, where a campaign's ledgers and :data:`UNRECORDED_FILE` are.
        repo: the git checkout whose HEAD's history decides whether a commit's code is
            recorded.

    Returns:
        :data:`COLUMNS`: ``commit`` (7 hex digits, None when not recorded), ``dirty``
        (None: unknown), ``code`` (``recorded``, ``recorded, tree unknown`` (the commit
        is in the history, the tree's state was not recorded), ``code not recorded``,
        ``code not recorded (dirty tree)`` or ``unknown``), the library versions and ``cpu_model``
        (None: not recorded), ``other_runs_max`` (the most other runs active on the
        machine at an evaluation; from a ledger, ``workers`` - 1; NaN: not recorded),
        ``other_runs_mean``, ``loadavg_1m_mean``, ``cpu_time_s`` (the run's process CPU
        seconds; NaN: not recorded) and ``provenance_from`` (``timing.json``, a ledger's
        name, or empty).
    """
    unrecorded, ledger, history = load_unrecorded(data), load_ledger(data), _History(repo)
    rows = []
    for runs in cells:
        for seed, curve in runs.curves.items():
            run = runs.spec.run_dir / f"seed{seed}"
            timing = _read_json(run / "timing.json")
            prov = timing.get("provenance") or _read_json(run / "metrics.json").get("provenance")
            prov = prov if isinstance(prov, dict) else {}
            entry = ledger.get(_job(runs, seed), {})
            commit = prov.get("commit") or entry.get("commit") or None
            dirty = prov.get("dirty") if prov else None
            others = timing.get("other_runs_max")
            if others is None and (workers := _int_or_none(entry.get("workers"))) is not None:
                others = max(0, workers - 1)
            cpu = curve["cpu_time_s"].iloc[-1] if "cpu_time_s" in curve.columns else None
            rows.append(
                {
                    "kind": runs.spec.kind,
                    "cell": runs.spec.name,
                    "seed": seed,
                    "commit": commit[:7] if commit else None,
                    "dirty": dirty,
                    "code": _code(commit, dirty, unrecorded, history),
                    "torch": prov.get("torch"),
                    "stable_baselines3": prov.get("stable_baselines3"),
                    "highway_env": prov.get("highway_env"),
                    "cpu_model": prov.get("cpu_model"),
                    "other_runs_max": float("nan") if others is None else float(others),
                    "other_runs_mean": _float(timing.get("other_runs_mean")),
                    "loadavg_1m_mean": _float(timing.get("loadavg_1m_mean")),
                    "cpu_time_s": _float(cpu),
                    "provenance_from": "timing.json" if prov else entry.get("ledger", ""),
                }
            )
    return pd.DataFrame(rows, columns=list(COLUMNS))


def _float(value: Any) -> float:
    try:
        return float("nan") if value is None else float(value)
    except (TypeError, ValueError):
        return float("nan")


def sharing_flags(provenance: pd.DataFrame) -> dict[str, str]:
    """Cell name -> :data:`SHARED_FLAG` when any of its seeds had other runs beside it,
    else :data:`UNKNOWN_SHARING_FLAG` when any seed's sharing is not recorded, else
    ``""``."""
    out: dict[str, str] = {}
    for cell, rows in provenance.groupby("cell", sort=False):
        others = rows["other_runs_max"].astype(float)
        if (others > 0).any():
            out[str(cell)] = SHARED_FLAG
        elif others.isna().any():
            out[str(cell)] = UNKNOWN_SHARING_FLAG
        else:
            out[str(cell)] = ""
    return out


def sharing_note() -> str:
    """The footnote under a wall-time table that carries :func:`sharing_flags`."""
    return (
        f"{SHARED_FLAG}: at least one seed of the cell ran while other runs shared the"
        " machine (`timing.json` `other_runs_max` > 0, or `workers` > 1 in the campaign's"
        " `jobs.csv`, which counts only its own runner's runs), so its wall times are"
        f" longer than alone; {UNKNOWN_SHARING_FLAG}: a seed's sharing is not recorded."
    )


def label(value: Any) -> str:
    """A provenance value for a Markdown table: ``"not recorded"`` for None / NaN."""
    if value is None or value is pd.NA or (isinstance(value, float) and math.isnan(value)):
        return "not recorded"
    if isinstance(value, float) and value.is_integer():
        return str(int(value))
    return str(value)
