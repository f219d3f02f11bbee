"""What tests import: the repository root, the tiny ("smoke") parameter set, and helpers
to write params files and run stages or check modules in fresh processes.

``TINY`` is the smoke profile CI runs end to end (``tests/test_pipeline.py``): every
stage of dvc.yaml, in minutes. Fixtures live in ``conftest.py``; import helpers from here,
not from ``conftest``.
"""

from __future__ import annotations

import copy
import importlib.util
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

import yaml

from taec.params import Params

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


_TINY_GIVEN: dict[str, Any] = {
    "seed": 0,
    "vehicle": {"speed_max_mps": 15.0},
    "lattice": {
        "longitudinal_m": {"min": 8.0, "max": 40.0, "count": 5},
        "lateral_m": {"min": -8.0, "max": 8.0, "count": 5},
        "heading_deg": {"min": -60.0, "max": 60.0, "count": 5},
    },
    "speed_profile": {
        "horizon_s": 2.0,
        "v0_mps": {"min": 0.0, "max": 15.0, "count": 4},
        "a0_mps2": {"min": -1.0, "max": 1.0, "count": 2},
        "v_end_mps": {"min": 0.0, "max": 15.0, "count": 4},
        "min_path_fraction": 0.5,
    },
    "library": {
        "horizons": [1, 10, 20],
        "bins": {"x_m": 0.5, "y_m": 0.2, "heading_deg": 2.0, "v_mps": 0.5, "arc_m": 0.5},
    },
    "diversity": {"v0_mps": [5.0, 10.0], "steer_grid": 9, "accel_grid": 5, "decoder_samples": 500},
    "vae": {
        "latent_dims": [2, 5],
        "main_horizon": 10,
        "main_latent_dim": 5,
        "hidden": 16,
        "embed": 16,
        "epochs": 2,
        "batch_size": 256,
        "device": "cpu",
    },
    "scenarios": {"names": ["roundabout"], "preview_episodes": 1, "reference_episodes": 2},
    "reward": {"success": 10.0},
    "bev": {"size_px": 64, "m_per_px": 0.8},
    "methods": {
        "names": ["taec", "sac_constant"],
        "latent_box": 2.0,
        "encoder": "lean",
        "features_dim": 32,
        "sac": {"learning_starts": 10, "batch_size": 8, "buffer_size": 500},
        "ppo": {"n_steps": 16, "batch_size": 8, "n_epochs": 2},
        "overrides": {"taec": {}, "sac_constant": {}},
    },
    "train": {
        "seeds": [0],
        "iterations": 20,
        "eval_every": 10,
        "eval_episodes": 1,
        "n_envs": 1,
        "checkpoint_every": 10,
        "executor": "sequential",
    },
    "recording": {"enabled": True, "train_every_episodes": 1, "bev_every_steps": 1},
    "report": {
        "iteration_budgets": [10, 20],
        "wall_time_budgets_s": [60, 3600],
        "env_step_budgets": [100, 1000],
        "success_thresholds": [0.6, 0.9],
        "final_window": 1,
    },
    "ablation": {
        "scenario": "roundabout",
        "horizons": [10],
        "latent_dims": [2],
        "seeds": [0],
        "iterations": 20,
    },
}

TINY: dict[str, Any] = Params.model_validate(_TINY_GIVEN).model_dump(mode="json")
"""The smoke profile, every key spelled out (a params file must list them all): the keys
above, and the schema's defaults for the rest, as before that rule."""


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
