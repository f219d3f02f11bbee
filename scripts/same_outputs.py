"""Do two commits give the same pipeline outputs? The smoke profile, run at both.

Issue 16's refactors must preserve behaviour: the same params give the same outputs. This
runs ``dvc repro`` on the test suite's smoke profile (``tests.helpers.TINY``) in two
scratch copies, one of the working tree and one of ``BASE`` (a git ref), and compares every
metrics file, curve and table they write under ``data/``, with wall-clock fields removed.

    python scripts/same_outputs.py BASE            # e.g. b6b85fa
    python scripts/same_outputs.py BASE --rename '*metrics.json:final_=last_'  # a key rename

Prints one line per compared file and ``same: N files`` or the differing files; exits 1
when any differ. Takes two smoke repros (about 4-8 min each on this 2-core VM).
"""

from __future__ import annotations

import argparse
import fnmatch
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from tests.helpers import smoke_tree  # noqa: E402

CLOCK_KEYS = (
    "wall_time_s",
    "cpu_time_s",
    "train_seconds",
    "iterations_per_s",
    "env_steps_per_s",
    "seconds",
)
"""Fields that measure the clock, not the computation; dropped before comparing."""
PROVENANCE_KEYS = ("provenance",)
"""Fields that name the code and machine (a run's commit differs between the two trees);
dropped before comparing."""
COMPARED = ("*.json", "*.csv", "*.md")


def _strip(x: Any, rename: dict[str, str]) -> Any:
    """``x`` without clock fields, its keys' prefixes renamed as ``rename`` says."""
    if isinstance(x, dict):
        out = {}
        for k, v in x.items():
            if any(c in k for c in CLOCK_KEYS) or k in PROVENANCE_KEYS:
                continue
            for old, new in rename.items():
                k = new + k[len(old) :] if k.startswith(old) else k
            out[k] = _strip(v, rename)
        return out
    if isinstance(x, list):
        return [_strip(v, rename) for v in x]
    return x


def _content(path: Path, rename: dict[str, str]) -> Any:
    """A file's comparable content: JSON without clock fields; CSV without clock columns."""
    if path.suffix == ".json":
        return _strip(json.loads(path.read_text()), rename)
    if path.suffix == ".csv":
        import pandas as pd

        df = pd.read_csv(path)
        return df.drop(columns=[c for c in df.columns if any(k in c for k in CLOCK_KEYS)]).to_csv()
    return path.read_text()


def _repro(root: Path) -> None:
    env = dict(os.environ, PYTHONPATH=str(root))
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env["PATH"]
    subprocess.run([sys.executable, "-m", "dvc", "repro", "--quiet"], cwd=root, env=env, check=True)


def _outputs(root: Path, renames: list[tuple[str, str, str]]) -> dict[str, Any]:
    """Every compared file under ``root/data`` -> its content; ``renames`` holds
    ``(file glob, old key prefix, new key prefix)``."""
    data = root / "data"

    def rename(p: Path) -> dict[str, str]:
        rel = str(p.relative_to(data))
        return {old: new for glob, old, new in renames if fnmatch.fnmatch(rel, glob)}

    timing = {"timing.json"}  # wall clock only
    return {
        str(p.relative_to(data)): _content(p, rename(p))
        for pattern in COMPARED
        for p in sorted(data.rglob(pattern))
        if p.name not in timing and "recordings" not in p.parts
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("base", help="git ref to compare the working tree against")
    ap.add_argument(
        "--rename",
        action="append",
        default=[],
        metavar="GLOB:OLD=NEW",
        help="in files matching GLOB (e.g. '*metrics.json'), JSON key prefix OLD is NEW"
        " since BASE (applied to BASE's outputs; repeatable)",
    )
    a = ap.parse_args()
    renames = []
    for r in a.rename:
        glob, _, pair = r.rpartition(":")
        old, _, new = pair.partition("=")
        renames.append((glob or "*", old, new))
    with tempfile.TemporaryDirectory() as tmp:
        base_src = Path(tmp) / "base_src"
        subprocess.run(
            ["git", "worktree", "add", "--detach", "-q", str(base_src), a.base],
            cwd=REPO,
            check=True,
        )
        try:
            trees = {
                "work": smoke_tree(REPO, Path(tmp) / "work"),
                a.base: smoke_tree(base_src, Path(tmp) / "base"),
            }
        finally:
            subprocess.run(
                ["git", "worktree", "remove", "--force", str(base_src)], cwd=REPO, check=True
            )
        outs = {}
        for name, root in trees.items():
            print(f"dvc repro ({name}) in {root}", flush=True)
            _repro(root)
            outs[name] = _outputs(root, renames if name == a.base else [])
    work, base = outs["work"], outs[a.base]
    differ = sorted(k for k in set(work) | set(base) if work.get(k) != base.get(k))
    for k in sorted(set(work) | set(base)):
        print(f"{'DIFFERS' if k in differ else 'same   '} {k}")
    if differ:
        print(f"differ: {len(differ)} of {len(set(work) | set(base))} files")
        return 1
    print(f"same: {len(work)} files")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
