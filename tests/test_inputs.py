"""A missing or damaged upstream file stops a stage with one line and touches nothing.

Issue 17: before, a truncated ``skills.parquet`` ended the vae stage in a nine-frame
traceback, and a ``model.pt`` with 64 zeroed bytes was trained on silently.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch

from taec.inputs import InputError, check_zip_input, read_parquet_input
from taec.io import write_parquet
from taec.layout import DataLayout
from taec.params import load_params
from taec.vae.model import SkillVAE, VaeConfig
from tests.helpers import REPO, run_stage, tiny_dict, write_params


def _digest(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def _truncated_parquet(path: Path) -> Path:
    write_parquet(pd.DataFrame({"x": np.arange(1000.0)}), path)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    return path


def _damaged_model(path: Path) -> Path:
    torch.manual_seed(0)
    SkillVAE(VaeConfig.from_params(load_params(REPO / "params.yaml"), 10, 5)).save(path)
    data = bytearray(path.read_bytes())
    mid = len(data) // 2
    data[mid : mid + 64] = bytes(64)
    path.write_bytes(bytes(data))
    return path


def test_readers_name_the_file_and_the_stage_that_rebuilds_it(tmp_path: Path) -> None:
    bad = _truncated_parquet(tmp_path / "skills.parquet")
    with pytest.raises(InputError, match=r"skills.parquet: unreadable .*rebuild it: dvc repro x"):
        read_parquet_input(bad, "dvc repro x")
    with pytest.raises(InputError, match=r"no such file \(build it: dvc repro y\)"):
        read_parquet_input(tmp_path / "absent.parquet", "dvc repro y")
    model = _damaged_model(tmp_path / "model.pt")
    with pytest.raises(InputError, match=r"model.pt: damaged .*rebuild it: dvc repro vae@10-5"):
        check_zip_input(model, "dvc repro vae@10-5")
    good = tmp_path / "good.pt"
    SkillVAE(VaeConfig.from_params(load_params(REPO / "params.yaml"), 10, 5)).save(good)
    check_zip_input(good, "unused")  # an intact model passes


def _one_line_exit_2(proc: object) -> str:
    assert proc.returncode == 2, proc.stderr  # type: ignore[attr-defined]
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]  # type: ignore[attr-defined]
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr  # type: ignore[attr-defined]
    return lines[0]


def test_vae_stage_on_a_truncated_library(tmp_path: Path) -> None:
    params = write_params(tmp_path / "params.yaml", tiny_dict())
    horizon, latent = tiny_dict()["library"]["horizons"][0], tiny_dict()["vae"]["latent_dims"][0]
    layout = DataLayout(tmp_path / "data")
    layout.library(horizon).mkdir(parents=True)
    _truncated_parquet(layout.library(horizon) / "skills.parquet")
    out = layout.vae(horizon, latent)
    before = _digest(tmp_path)
    args = ["--horizon", str(horizon), "--latent", str(latent), "--params", str(params)]
    args += ["--data", str(layout.root)]
    line = _one_line_exit_2(run_stage("stages/vae.py", *args))
    assert "skills.parquet: unreadable" in line and f"dvc repro library@{horizon}" in line
    assert _digest(tmp_path) == before and not out.exists()


def test_library_stage_on_a_missing_raw_file(tmp_path: Path) -> None:
    params = write_params(tmp_path / "params.yaml", tiny_dict())
    horizon = str(tiny_dict()["library"]["horizons"][0])
    args = ["--horizon", horizon, "--params", str(params), "--data", str(tmp_path / "none")]
    line = _one_line_exit_2(run_stage("stages/library.py", *args))
    assert "trajectories.parquet: no such file (build it: dvc repro generate)" in line
    assert not (tmp_path / "none").exists()


def test_train_stage_on_a_damaged_vae(tmp_path: Path) -> None:
    d = tiny_dict()
    params = write_params(tmp_path / "params.yaml", d)
    t, z = d["vae"]["main_horizon"], d["vae"]["main_latent_dim"]
    model = tmp_path / "data" / "vae" / f"T{t}_z{z}" / "model.pt"
    model.parent.mkdir(parents=True)
    _damaged_model(model)
    before = _digest(tmp_path)
    assert "taec" in d["methods"]["names"]
    args = ["--scenario", d["scenarios"]["names"][0], "--method", "taec", "--params", str(params)]
    line = _one_line_exit_2(run_stage("stages/train.py", *args, "--data", str(tmp_path / "data")))
    assert "model.pt: damaged" in line and f"dvc repro vae@{t}-{z}" in line
    assert _digest(tmp_path) == before
