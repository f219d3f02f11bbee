"""Provenance: the code and machine behind a run, who shared the machine, and that every
commit the committed results name can still be checked out (issue 44 §7)."""

from __future__ import annotations

import csv
import importlib.metadata
import json
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml

from taec.provenance import (
    ActiveRun,
    SharingSampler,
    code_provenance,
    commit_in_history,
    machine_provenance,
    other_active_runs,
)
from taec.report.provenance import UNRECORDED_FILE

REPO = Path(__file__).resolve().parents[1]
MEASURED = REPO / "docs" / "measured"


def _git(repo: Path, *args: str) -> str:
    out = subprocess.run(
        ["git", "-c", "user.name=t", "-c", "user.email=t@t", "-C", str(repo), *args],
        check=True,
        capture_output=True,
        text=True,
    )
    return out.stdout.strip()


@pytest.fixture
def repo(tmp_path: Path) -> Path:
    """A git checkout with a tracked ``taec/x.py`` and ``params.yaml``, committed."""
    r = tmp_path / "repo"
    (r / "taec").mkdir(parents=True)
    (r / "taec" / "x.py").write_text("A = 1\n")
    (r / "params.yaml").write_text("a: 1\n")
    _git(r, "init", "-q")
    _git(r, "add", ".")
    _git(r, "commit", "-q", "-m", "first")
    return r


@pytest.fixture
def sleeper() -> Iterator[subprocess.Popen[bytes]]:
    """A live process other than this one (another run's stand-in)."""
    proc = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        yield proc
    finally:
        proc.kill()
        proc.wait()


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_code_provenance_is_dirty_after_a_code_edit_not_a_params_edit(repo: Path) -> None:
    head = _git(repo, "rev-parse", "HEAD")
    assert code_provenance(repo) == {"commit": head, "dirty": False}
    (repo / "params.yaml").write_text("a: 2\n")  # what `dvc exp run -S` does
    (repo / "taec" / "new.py").write_text("B = 2\n")  # untracked: not part of the commit
    assert code_provenance(repo) == {"commit": head, "dirty": False}
    (repo / "taec" / "x.py").write_text("A = 2\n")
    assert code_provenance(repo) == {"commit": head, "dirty": True}
    assert code_provenance(repo / "taec") == {"commit": head, "dirty": True}  # any subdir


def test_code_provenance_outside_a_checkout_is_unknown(tmp_path: Path) -> None:
    assert code_provenance(tmp_path) == {"commit": None, "dirty": None}


def test_commit_in_history(repo: Path, tmp_path: Path) -> None:
    first = _git(repo, "rev-parse", "HEAD")
    _git(repo, "checkout", "-q", "-b", "side")
    (repo / "taec" / "x.py").write_text("A = 3\n")
    _git(repo, "commit", "-q", "-am", "side")
    side = _git(repo, "rev-parse", "HEAD")
    _git(repo, "checkout", "-q", "-")
    assert commit_in_history(repo, first) is True
    assert commit_in_history(repo, first[:7]) is True
    assert commit_in_history(repo, side) is False  # in the repository, not in HEAD's history
    assert commit_in_history(repo, "e50e067") is False  # nowhere
    assert commit_in_history(tmp_path / "nowhere", first) is None


def test_machine_provenance_names_the_cpu_and_the_libraries() -> None:
    m = machine_provenance()
    assert m["torch"] == importlib.metadata.version("torch")
    assert m["stable_baselines3"] == importlib.metadata.version("stable-baselines3")
    assert m["highway_env"] == importlib.metadata.version("highway-env")
    assert m["python"].count(".") == 2
    if Path("/proc/cpuinfo").is_file() and "model name" in Path("/proc/cpuinfo").read_text():
        assert isinstance(m["cpu_model"], str) and m["cpu_model"]


def test_the_registry_counts_live_runs_and_drops_dead_ones(
    tmp_path: Path, sleeper: subprocess.Popen[bytes]
) -> None:
    where = tmp_path / "active"
    with ActiveRun("a", where) as a:
        assert a.entry is not None and a.entry.is_file()
        assert a.others() == 0  # itself is not counted
        (where / f"{sleeper.pid}-other").write_text("{}")
        dead = where / f"{_dead_pid()}-killed"
        dead.write_text("{}")
        (where / "not-an-entry").write_text("")
        assert a.others() == 1
        assert not dead.exists()  # a dead run's entry is removed
        with ActiveRun("b", where):  # another run in this very process counts too
            assert a.others() == 2
        assert a.others() == 1
    assert a.entry is None and len(list(where.glob(f"{os.getpid()}-*"))) == 0
    assert other_active_runs(None, where) == 1


def test_an_unwritable_registry_leaves_sharing_unknown(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("")
    run = ActiveRun("a", blocker / "active")  # a file where the directory should be
    assert run.entry is None and run.others() is None
    totals: dict[str, float] = {}
    s = SharingSampler(run, totals)
    s.sample()
    summary = s.summary()
    assert summary["other_runs_max"] is None and summary["other_runs_mean"] is None
    assert summary["sharing_samples"] == 1


def test_the_sampler_keeps_the_most_and_the_mean_of_other_runs(
    tmp_path: Path, sleeper: subprocess.Popen[bytes]
) -> None:
    where = tmp_path / "active"
    totals: dict[str, float] = {}
    with ActiveRun("a", where) as run:
        s = SharingSampler(run, totals)
        s.sample()  # alone
        other = where / f"{sleeper.pid}-other"
        other.write_text("{}")
        s.sample()
        s.sample()
        other.unlink()
        s.sample()
    summary = SharingSampler(run, json.loads(json.dumps(totals))).summary()  # as resumed
    assert summary["other_runs_max"] == 1
    assert summary["other_runs_mean"] == pytest.approx(0.5)
    assert summary["sharing_samples"] == 4
    assert summary["loadavg_1m_mean"] is not None and summary["loadavg_1m_mean"] >= 0


def _commits_in(value: Any) -> Iterator[str]:
    """Every value of a key named ``commit`` in a parsed JSON / YAML document."""
    if isinstance(value, dict):
        for k, v in value.items():
            if k == "commit" and isinstance(v, str) and v:
                yield v
            else:
                yield from _commits_in(v)
    elif isinstance(value, list):
        for v in value:
            yield from _commits_in(v)


def measured_commits(root: Path) -> dict[str, set[str]]:
    """Commit -> the files under ``root`` that name it: CSV columns named ``commit``, and
    JSON / YAML keys named ``commit`` (:data:`UNRECORDED_FILE` aside)."""
    out: dict[str, set[str]] = {}
    for path in sorted(root.rglob("*")):
        if not path.is_file() or path.name == UNRECORDED_FILE:
            continue
        found: list[str] = []
        if path.suffix == ".csv":
            with path.open(newline="") as fh:
                found = [r["commit"] for r in csv.DictReader(fh) if r.get("commit")]
        elif path.suffix == ".json":
            found = list(_commits_in(json.loads(path.read_text())))
        elif path.suffix in (".yaml", ".yml"):
            found = list(_commits_in(yaml.safe_load(path.read_text())))
        for c in found:
            out.setdefault(c, set()).add(str(path.relative_to(root)))
    return out


def unrecorded_commits(root: Path) -> dict[str, str]:
    """Every :data:`UNRECORDED_FILE` under ``root``, merged: commit -> reason."""
    out: dict[str, str] = {}
    for path in sorted(root.rglob(UNRECORDED_FILE)):
        out.update({str(k): str(v) for k, v in (yaml.safe_load(path.read_text()) or {}).items()})
    return out


def test_measured_commits_are_collected_from_csv_json_and_yaml(tmp_path: Path) -> None:
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "jobs.csv").write_text("job,commit\nx,abc1234\ny,\n")
    (tmp_path / "a" / "timing.json").write_text('{"provenance": {"commit": "def5678"}}')
    (tmp_path / "b.yaml").write_text("runs:\n  - commit: 0123abc\n")
    (tmp_path / UNRECORDED_FILE).write_text("fedcba9: lost\n")
    assert measured_commits(tmp_path) == {
        "abc1234": {"a/jobs.csv"},
        "def5678": {"a/timing.json"},
        "0123abc": {"b.yaml"},
    }
    assert unrecorded_commits(tmp_path) == {"fedcba9": "lost"}


def test_every_commit_the_measured_results_name_is_in_heads_history() -> None:
    try:
        shallow = _git(REPO, "rev-parse", "--is-shallow-repository")
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout (or no git): commits cannot be checked")
    if shallow == "true":
        pytest.skip("a shallow clone lacks the history: `git fetch --unshallow` to check")
    named = measured_commits(MEASURED)
    unrecorded = unrecorded_commits(MEASURED)
    assert "c590c2c" in named and "e50e067" in named  # the collector finds the ledgers
    lost = {
        c: sorted(files)
        for c, files in named.items()
        if c not in unrecorded and commit_in_history(REPO, c) is not True
    }
    assert not lost, (
        "commits named under docs/measured/ but not in HEAD's history (push them, or list"
        f" them with a reason in an {UNRECORDED_FILE}): {lost}"
    )
    for c, why in unrecorded.items():
        assert why.strip(), f"{c}: give the reason its code is not recorded"
        assert commit_in_history(REPO, c) is not True, f"{c} is in the history: unlist it"
