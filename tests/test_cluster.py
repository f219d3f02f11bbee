"""Cluster mode with no shared filesystem (issue 19 §1): a real two-node Ray cluster on
the loopback address, whose worker node cannot see the driver's data root (a private
mount namespace binds an empty directory over it), gives the results of the local
executor; checkpoints and large files go through ``train.storage`` (a ``file://`` URI
both nodes see, standing in for an object store)."""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pandas as pd
import pytest

from taec.curves import CLOCK_COLUMNS
from taec.methods.experiment import Cell, run_cell
from taec.params import Params
from taec.vae.model import SkillVAE, VaeConfig
from tests.helpers import tiny_dict

pytestmark = pytest.mark.slow

RAY = str(Path(sys.executable).with_name("ray"))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _can_hide_a_directory(tmp: Path) -> bool:
    """Whether this machine lets an unprivileged mount namespace bind over a directory."""
    (tmp / "seen").mkdir(parents=True)
    (tmp / "seen/x").touch()
    (tmp / "empty").mkdir()
    r = subprocess.run(
        [
            "unshare",
            "-rm",
            "--propagation",
            "private",
            "sh",
            "-c",
            f"mount --bind {tmp / 'empty'} {tmp / 'seen'} && test ! -e {tmp / 'seen/x'}",
        ],
        capture_output=True,
    )
    return r.returncode == 0


def _wait_for_cpus(address: str, cpus: float, timeout_s: float = 120.0) -> None:
    code = (
        "import ray, time, sys\n"
        f"ray.init(address={address!r}, logging_level=40)\n"
        f"t = time.monotonic() + {timeout_s}\n"
        f"while ray.cluster_resources().get('CPU', 0) < {cpus} and time.monotonic() < t:\n"
        "    time.sleep(0.5)\n"
        f"sys.exit(0 if ray.cluster_resources().get('CPU', 0) >= {cpus} else 1)\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=timeout_s + 60)


@pytest.fixture
def two_nodes(tmp_path: Path, ray_token: str) -> Iterator[tuple[str, Path]]:
    """A head with no CPUs and a 2-CPU worker node that sees an empty ``data/``; yields
    the cluster address and that hidden data root."""
    if shutil.which("unshare") is None or not _can_hide_a_directory(tmp_path / "probe"):
        pytest.skip("no unprivileged mount namespaces here")
    data, empty = tmp_path / "data", tmp_path / "empty"
    data.mkdir()
    empty.mkdir()
    port = _free_port()
    address = f"127.0.0.1:{port}"
    env = dict(os.environ, RAY_USAGE_STATS_ENABLED="0")
    env.pop("RAY_ADDRESS", None)
    common = ["--block", "--disable-usage-stats", "--node-ip-address=127.0.0.1"]
    head = subprocess.Popen(
        [
            RAY,
            "start",
            "--head",
            f"--port={port}",
            "--num-cpus=0",
            "--include-dashboard=false",
            *common,
        ],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    worker_cmd = (
        f"mount --bind {empty} {data} && exec {RAY} start --address={address}"
        f" --num-cpus=2 {' '.join(common)}"
    )
    worker = subprocess.Popen(
        ["unshare", "-rm", "--propagation", "private", "sh", "-c", worker_cmd],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        _wait_for_cpus(address, 2)
        yield address, data
    finally:
        for proc in (worker, head):
            try:
                os.killpg(proc.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
        for proc in (worker, head):
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)


def test_a_worker_node_that_cannot_see_data_gives_the_local_results(
    two_nodes: tuple[str, Path], tmp_path: Path
) -> None:
    address, data = two_nodes
    d = tiny_dict()
    d["scenarios"] = {"names": ["highway"], "preview_episodes": 1}
    d["train"].update(seeds=[0, 1], iterations=20, checkpoint_every=10, executor="ray")
    d["train"]["storage"] = f"file://{tmp_path / 'store'}"
    params = Params.model_validate(d)
    vae = data / "vae/T10_z5/model.pt"
    vae.parent.mkdir(parents=True)
    SkillVAE(VaeConfig.from_params(params, 10, 5)).save(vae)

    def cell(root: Path) -> Cell:
        return Cell(
            "highway",
            "taec",
            (0, 1),
            20,
            root / "runs",
            root / "summary",
            root / "checkpoints/train/highway/taec",
            vae,
            storage_key="checkpoints/train/highway/taec",
        )

    on_cluster = run_cell(cell(data), params, address=address)
    local_params = Params.model_validate(
        {**d, "train": {**d["train"], "executor": "local", "storage": None}}
    )
    local = run_cell(cell(tmp_path / "local"), local_params)
    for a, b in zip(on_cluster, local, strict=True):
        pd.testing.assert_frame_equal(
            pd.DataFrame(a.curve).drop(columns=list(CLOCK_COLUMNS)),
            pd.DataFrame(b.curve).drop(columns=list(CLOCK_COLUMNS)),
        )
        assert a.metrics == b.metrics
    for seed in (0, 1):
        run, ref = data / f"runs/seed{seed}", tmp_path / f"local/runs/seed{seed}"
        assert (run / "metrics.json").read_bytes() == (ref / "metrics.json").read_bytes()
        assert (run / "model.zip").read_bytes() == (ref / "model.zip").read_bytes()
        mcaps = sorted(p.name for p in (run / "recordings").glob("*.mcap"))
        assert mcaps and mcaps == sorted(p.name for p in (ref / "recordings").glob("*.mcap"))
        for name in mcaps:
            assert (run / "recordings" / name).read_bytes() == (
                ref / "recordings" / name
            ).read_bytes()
    # the workers wrote nothing into the driver's data root (they could not see it), and
    # the storage holds no checkpoint once the outputs are final
    assert not (data / "checkpoints").exists()
    assert not any(p.is_file() for p in (tmp_path / "store").rglob("*"))
