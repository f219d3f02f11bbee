"""What tests import: the repository root, the tiny ("smoke") parameter set, and helpers
to write params files and run stages or check modules in fresh processes.

``TINY`` is the smoke profile CI runs end to end (``tests/test_pipeline.py``): every
stage of dvc.yaml, in minutes. It is ``profiles/smoke.yaml`` resolved over params.yaml.
Fixtures live in ``conftest.py``; import helpers from here, not from ``conftest``.
"""

from __future__ import annotations

import copy
import importlib.util
import json
import os
import shutil
import subprocess
import sys
from collections.abc import Iterator, Mapping
from pathlib import Path
from types import ModuleType
from typing import Any

import yaml

from taec.profiles import resolve_profile

REPO = Path(__file__).resolve().parents[1]


def load_script(relative: str, name: str) -> ModuleType:
    """Import the script at ``REPO / relative`` (a benchmark or a docs/measured probe,
    outside any package) as module ``name``, registered in ``sys.modules`` so that its
    dataclasses can look their module up."""
    spec = importlib.util.spec_from_file_location(name, REPO / relative)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


SMOKE_PROFILE = REPO / "profiles" / "smoke.yaml"
"""The smoke profile's file: the keys where it differs from params.yaml."""

TINY: dict[str, Any] = resolve_profile(SMOKE_PROFILE, REPO / "params.yaml", REPO / "profiles")
"""The smoke profile, resolved: params.yaml with ``profiles/smoke.yaml`` merged over it,
every key spelled out (a params file must list them all)."""


def leaves(d: Mapping[str, Any], prefix: str = "") -> Iterator[tuple[str, Any]]:
    """Every leaf of a nested mapping as ``("a.b.c", value)``; an empty mapping is a leaf."""
    for k, v in d.items():
        if isinstance(v, Mapping) and v:
            yield from leaves(v, f"{prefix}{k}.")
        else:
            yield f"{prefix}{k}", v


def tiny_dict() -> dict[str, Any]:
    """A deep copy of the tiny params mapping, to edit freely."""
    return copy.deepcopy(TINY)


def write_params(path: Path, data: dict[str, Any]) -> Path:
    """Write ``data`` as YAML to ``path``; return the path."""
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def run_stage(*args: str, cwd: Path = REPO) -> subprocess.CompletedProcess[str]:
    """Run ``python stages/<...>`` in a subprocess, capturing output."""
    env = dict(os.environ, PYTHONPATH=str(REPO))
    return subprocess.run(
        [sys.executable, *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=600
    )


def json_from_module(module: str, *args: str, timeout: int = 900) -> dict[str, Any]:
    """Run ``python -m module *args`` in a fresh process; return the JSON on its last line.

    Scenario checks run this way: highway-env's intersection changes IDMVehicle class
    attributes process-wide, so each scenario needs its own process.
    """
    env = dict(os.environ, PYTHONPATH=str(REPO))
    r = subprocess.run(
        [sys.executable, "-m", module, *args],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    assert r.returncode == 0, r.stderr[-4000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


PIPELINE_FILES = (
    "dvc.yaml",
    "pyproject.toml",
    "taec",
    "stages",
    ".dvc/config",
    ".dvc/.gitignore",
    ".dvc/plots",
    ".dvcignore",  # caches under __pycache__ are not code (numba writes them mid-run)
)
"""What a scratch copy of the pipeline needs (relative to a checkout)."""


def smoke_tree(src: Path, dst: Path) -> Path:
    """A scratch pipeline at ``dst``: :data:`PIPELINE_FILES` copied from the checkout
    ``src``, the smoke profile as its params.yaml, and a fresh git repository (DVC's
    root). Returns ``dst``; ``dvc repro`` there runs every stage on :data:`TINY`."""
    for name in PIPELINE_FILES:
        s, d = src / name, dst / name
        d.parent.mkdir(parents=True, exist_ok=True)
        if s.is_dir():
            shutil.copytree(s, d, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy2(s, d)
    write_params(dst / "params.yaml", TINY)
    subprocess.run(["git", "init", "-q"], cwd=dst, check=True)
    return dst
