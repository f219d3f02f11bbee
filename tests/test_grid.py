"""The grid stage (issue 44 §4): every out-of-date run of every cell at once, the cells
collecting them with the bytes a run of their own writes, and only changed runs trained."""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import shutil
import signal
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pandas as pd
import pytest
import torch

from taec.curves import CLOCK_COLUMNS
from taec.grid import cell_digest, grid_cells, grid_runs, most_in_flight, run_grid
from taec.layout import DataLayout
from taec.methods.experiment import run_cell
from taec.params import Params
from taec.vae.model import SkillVAE, VaeConfig
from tests.helpers import REPO, tiny_dict
from tests.test_cluster import RAY, _free_port, _wait_for_cpus

DVC_YAML = REPO / "dvc.yaml"


def _params(**changes: object) -> Params:
    """Two train cells (roundabout TaEc-RL and SAC-constant) and two ablation cells."""
    d = tiny_dict()
    d["train"].update(executor="local", workers=2)
    d["recording"]["train_every_episodes"] = 0
    for dotted, value in changes.items():
        node = d
        *parents, leaf = dotted.split("__")
        for k in parents:
            node = node[k]
        node[leaf] = value
    return Params.model_validate(d)


def _vaes(params: Params, root: Path) -> DataLayout:
    layout = DataLayout(root)
    for t, z in {
        (10, 5),
        *((t, z) for t in params.ablation.horizons for z in params.ablation.latent_dims),
    }:
        torch.manual_seed(0)
        path = layout.vae_model(t, z)
        path.parent.mkdir(parents=True, exist_ok=True)
        SkillVAE(VaeConfig.from_params(params, t, z)).save(path)
    return layout


def test_cell_digest_follows_code_and_recording_but_not_another_learner() -> None:
    p = _params().model_dump(mode="json")
    item = {"scenario": "roundabout", "method": "sac_constant"}
    base = cell_digest(DVC_YAML, "train", item, p)
    other = json.loads(json.dumps(p))
    other["methods"]["ppo"]["lr"] = 0.001  # PPO's: SAC-constant does not read it
    assert cell_digest(DVC_YAML, "train", item, other) == base
    other["recording"]["train_every_episodes"] = 7  # its recordings change
    assert cell_digest(DVC_YAML, "train", item, other) != base
    assert cell_digest(DVC_YAML, "train", {**item, "method": "taec"}, p) == base  # code alike


def test_cell_digest_changes_with_a_code_dep(tmp_path: Path) -> None:
    (tmp_path / "taec").mkdir()
    (tmp_path / "taec/a.py").write_text("x = 1\n")
    (tmp_path / "dvc.yaml").write_text(
        "stages:\n  train:\n    cmd: x\n    deps:\n      - data/vae/T${vae.main_horizon}.pt\n"
        "      - taec\n"
    )
    p = _params().model_dump(mode="json")
    item = {"scenario": "s", "method": "m"}
    before = cell_digest(tmp_path / "dvc.yaml", "train", item, p)
    (tmp_path / "taec/a.py").write_text("x = 2\n")
    assert cell_digest(tmp_path / "dvc.yaml", "train", item, p) != before


@pytest.mark.slow
def test_grid_runs_every_cell_at_once_and_cells_collect_the_same_bytes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    params = _params()
    grid_root, alone_root = tmp_path / "grid", tmp_path / "alone"
    layout = _vaes(params, grid_root)
    shutil.copytree(grid_root / "vae", alone_root / "vae")
    alone = DataLayout(alone_root)

    cells = grid_cells(params, layout, DVC_YAML)
    assert [c.stage for c in cells] == [
        "train@roundabout-taec",
        "train@roundabout-sac_constant",
        "ablation@10-2",
        "ablation@10-5",
    ]
    assert {r.state for r in grid_runs(cells, params, layout)} == {"todo"}
    trained = run_grid(params, layout, DVC_YAML)
    assert len(trained) == 4
    # two workers: runs of different cells were in flight together
    assert most_in_flight(trained) == 2
    assert {r.state for r in grid_runs(cells, params, layout)} == {"finished"}
    for gc in cells:
        manifest = json.loads(gc.manifest(layout).read_text())
        assert manifest["stage"] == gc.stage and set(manifest["runs"]) == {"seed0"}
        run_cell(gc.cell, params)  # collects: no process, no training
    assert {r.state for r in grid_runs(cells, params, layout)} == {"done"}
    assert run_grid(params, layout, DVC_YAML) == []  # nothing left to train
    # DVC reruns a cell whose run did not change (a train cell tracks methods.ppo too):
    # it reuses its output, the same bytes, and trains nothing
    seed_dir = cells[1].cell.run_dir / "seed0"
    before = {p: p.read_bytes() for p in seed_dir.rglob("*") if p.is_file()}
    capsys.readouterr()
    again = run_cell(cells[1].cell, params)
    assert "1 of 1 seeds trained already" in capsys.readouterr().out
    assert again[0].curve == pd.read_csv(seed_dir / "curve.csv").to_dict("records")
    assert {p: p.read_bytes() for p in seed_dir.rglob("*") if p.is_file()} == before

    # the same cells, each training its own run one at a time
    one = _params(train__workers=1)  # one run at a time, each in its own process
    for gc in grid_cells(one, alone, DVC_YAML):
        run_cell(gc.cell, one)
    for gc, ref in zip(cells, grid_cells(one, alone, DVC_YAML), strict=True):
        a, b = gc.cell.run_dir / "seed0", ref.cell.run_dir / "seed0"
        names = sorted(p.relative_to(a).as_posix() for p in a.rglob("*") if p.is_file())
        assert names == sorted(p.relative_to(b).as_posix() for p in b.rglob("*") if p.is_file())
        for name in names:
            if name == "curve.csv":  # equal but for the clocks
                ca, cb = (pd.read_csv(d / name).drop(columns=list(CLOCK_COLUMNS)) for d in (a, b))
                pd.testing.assert_frame_equal(ca, cb)
            elif name.endswith("index.parquet"):  # equal but for the .rrd sizes (below)
                ia, ib = (pd.read_parquet(d / name).drop(columns="rrd_bytes") for d in (a, b))
                pd.testing.assert_frame_equal(ia, ib)
            elif name != "timing.json" and not name.endswith((".rrd", ".rbl")):
                # timing.json: wall and CPU time, start and end; .rrd, .rbl: Rerun's row ids
                # differ between any two writes (tests/test_recording.py), its values not
                assert (a / name).read_bytes() == (b / name).read_bytes(), (gc.stage, name)

    # a change only SAC-constant reads trains SAC-constant alone; one nothing reads, none
    changed = _params(methods__overrides={"taec": {}, "sac_constant": {"gamma": 0.8}})
    todo = [
        r.name
        for r in grid_runs(grid_cells(changed, layout, DVC_YAML), changed, layout)
        if r.state == "todo"
    ]
    assert todo == ["train/roundabout/sac_constant/seed0"]
    unread = _params(methods__ppo__lr=0.001)
    states = {r.state for r in grid_runs(grid_cells(unread, layout, DVC_YAML), unread, layout)}
    assert states == {"done"}


@pytest.fixture
def four_cpus(ray_token: str) -> Iterator[str]:
    """A two-node Ray cluster on the loopback address, 2 CPUs each; yields its address."""
    port = _free_port()
    address = f"127.0.0.1:{port}"
    env = dict(os.environ, RAY_USAGE_STATS_ENABLED="0")
    env.pop("RAY_ADDRESS", None)
    common = ["--block", "--disable-usage-stats", "--node-ip-address=127.0.0.1", "--num-cpus=2"]
    head = [RAY, "start", "--head", f"--port={port}", "--include-dashboard=false", *common]
    nodes = [head, [RAY, "start", f"--address={address}", *common]]
    procs = []
    try:
        for cmd in nodes:
            procs.append(
                subprocess.Popen(
                    cmd,
                    env=env,
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL,
                    start_new_session=True,
                )
            )
            if cmd is head:
                _wait_for_cpus(address, 2)
        _wait_for_cpus(address, 4)
        yield address
    finally:
        for proc in reversed(procs):
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGTERM)
        for proc in reversed(procs):
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)


@pytest.mark.slow
def test_on_a_four_cpu_cluster_four_runs_are_in_flight_at_once(
    four_cpus: str, tmp_path: Path
) -> None:
    params = _params(
        train__seeds=[0, 1],
        train__executor="ray",
        train__storage=f"file://{tmp_path / 'store'}",
        ablation__horizons=[10],
        ablation__latent_dims=[5],
        ablation__seeds=[0],
    )
    layout = _vaes(params, tmp_path / "data")
    trained = run_grid(params, layout, DVC_YAML, address=four_cpus)
    assert len(trained) == 5  # 2 cells x 2 seeds, and the ablation's seed
    assert most_in_flight(trained) == 4
    for gc in grid_cells(params, layout, DVC_YAML):  # the cells collect through storage
        run_cell(gc.cell, params, address=four_cpus)
    assert {r.state for r in grid_runs(grid_cells(params, layout, DVC_YAML), params, layout)} == {
        "done"
    }


def test_the_progress_line_counts_runs_and_prints_each_finished_one(
    capsys: pytest.CaptureFixture[str],
) -> None:
    from taec.grid import GridCell, GridProgress, GridRun, train_cell
    from taec.methods.run import RunResult

    params = _params()
    cell = train_cell(params, DataLayout(Path("/nonexistent")), "roundabout", "sac_constant")
    gc = GridCell("train", "train@roundabout-sac_constant", cell)
    specs = cell.specs()
    specs = [specs[0], dataclasses.replace(specs[0], seed=1, label="roundabout/sac_constant/seed1")]
    runs = [GridRun(gc, s, "k", "todo") for s in specs]
    progress = GridProgress(runs, workers=1, minutes=lambda r: 10.0)
    assert "running 0, left 2, ~20 min to go" in progress.bar.postfix
    progress.started(specs[0])
    progress.started(specs[1])  # a worker's next run, before the first one's result is in
    assert "running 1, left 1" in progress.bar.postfix
    metrics = {"last_success_rate": 0.85, "last_road_completion": 0.9, "last_iteration": 10_000}
    progress.finished(RunResult(specs[0], [], metrics))
    progress.close()
    assert progress.bar.n == 1 and "left 0" in progress.bar.postfix
    out = capsys.readouterr().out
    assert f"done {specs[0].label}: success 0.85, completion 0.90 at iteration 10000" in out
