"""Training runs: seeding determinism, resume after a real kill, Ray fan-out, stage errors."""

from __future__ import annotations

import io
import json
import os
import signal
import socket
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch
from rerun.chunk import RrdReader

from taec.curves import CLOCK_COLUMNS
from taec.executor import ClusterUnreachable, check_reachable, run_jobs
from taec.io import ZIP_EPOCH
from taec.methods.episodes import episode_seed
from taec.methods.experiment import Cell, mean_curve, place_file, run_cell
from taec.methods.run import METRICS_PROVENANCE, RunSpec, train_run
from taec.params import Params
from taec.provenance import code_provenance, commit_in_history
from taec.recording import cli
from taec.recording.session import RunRecordings
from taec.vae.model import SkillVAE, VaeConfig
from tests.helpers import REPO, run_stage, tiny_dict, write_params

pytestmark = pytest.mark.slow


def _params(**train: object) -> Params:
    d = tiny_dict()
    d["scenarios"] = {"names": ["highway", "roundabout"], "preview_episodes": 1}
    d["train"].update(train)
    return Params.model_validate(d)


@pytest.fixture(scope="module")
def vae_path(tmp_path_factory: pytest.TempPathFactory) -> Path:
    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("vae") / "model.pt"
    SkillVAE(VaeConfig.from_params(_params(), 10, 5)).save(path)
    return path


def _spec(tmp: Path, vae: Path, seed: int = 0, method: str = "taec") -> RunSpec:
    return RunSpec("highway", method, seed, 20, str(tmp / f"ckpt{seed}"), vae.read_bytes())


def _deterministic(curve: list[dict]) -> list[dict]:
    return [{k: v for k, v in row.items() if k not in CLOCK_COLUMNS} for row in curve]


def test_same_seed_same_curve_other_seed_other_curve(tmp_path: Path, vae_path: Path) -> None:
    p = _params()
    a = train_run(_spec(tmp_path / "a", vae_path), p, progress=False)
    b = train_run(_spec(tmp_path / "b", vae_path), p, progress=False)
    c = train_run(_spec(tmp_path / "c", vae_path, seed=1), p, progress=False)
    assert _deterministic(a.curve) == _deterministic(b.curve)
    assert a.metrics == b.metrics
    assert a.files["curve.csv"] != b"" and a.files["model.zip"][:2] == b"PK"
    # the model's bytes depend on the model alone: no wall-clock dates in the archive
    assert a.files["model.zip"] == b.files["model.zip"]
    with zipfile.ZipFile(io.BytesIO(a.files["model.zip"])) as z:
        assert {i.date_time for i in z.infolist()} == {ZIP_EPOCH}
    # the recordings too: the index but for .rrd sizes, MCAP bytes (issue 17; why .rrd
    # bytes cannot agree: taec.recording.verify.rrd_content)
    ia, ib = (
        pd.read_parquet(io.BytesIO(r.files["recordings/index.parquet"])).drop(columns="rrd_bytes")
        for r in (a, b)
    )
    assert ia.equals(ib) and len(ia) >= 3
    for name in ia["mcap"]:
        assert a.files[f"recordings/{name}"] == b.files[f"recordings/{name}"]
    assert _deterministic(a.curve) != _deterministic(c.curve)
    assert [r["iteration"] for r in a.curve] == [0, 10, 20]
    for row in a.curve:  # the diagnostics beside the rates (issue 15 §1)
        assert row["ent_coef"] == pytest.approx(p.methods.sac.ent_coef)  # fixed alpha
        assert 0.0 <= row["saturation"] <= 1.0 and row["mean_decisions"] >= 1
        assert np.isfinite(row["initial_value"]) and np.isfinite(row["discounted_return"])
    assert a.curve[0]["initial_value"] != a.curve[-1]["initial_value"]  # the critic learned
    cpu = [row["cpu_time_s"] for row in a.curve]  # the process's CPU seconds so far
    assert cpu[0] >= 0 and cpu[-1] > cpu[0] and cpu == sorted(cpu)
    timing = json.loads(a.files["timing.json"])
    assert timing["cpu_time_s"] >= cpu[-1] > 0
    assert timing["provenance"]["commit"] is None  # a spec without the driver's provenance
    assert timing["provenance"]["torch"] == torch.__version__
    assert timing["sharing_samples"] == len(a.curve) + 1  # at the start and each evaluation
    assert isinstance(timing["other_runs_max"], int) and timing["other_runs_mean"] >= 0
    recorded = json.loads(a.files["metrics.json"])
    assert set(recorded["provenance"]) == set(METRICS_PROVENANCE)  # no sharing, no clocks
    assert recorded == a.metrics


def test_runs_record_every_eval_episode_and_recording_changes_nothing(
    tmp_path: Path, vae_path: Path
) -> None:
    p = _params()
    a = train_run(_spec(tmp_path / "a", vae_path), p, progress=False)
    index = pd.read_parquet(io.BytesIO(a.files["recordings/index.parquet"]))
    evals = index[index["kind"] == "eval"]
    assert list(evals["iteration"]) == [0, 10, 20]  # 3 evaluations x 1 episode
    assert (index["kind"] == "train").sum() >= 1 and index["episode_id"].is_unique
    for row in index.itertuples():
        assert f"recordings/{row.mcap}" in a.files and f"recordings/{row.rrd}" in a.files
    # training-episode files leave the 49 kB blueprint to the run's taec.rbl
    assert "recordings/taec.rbl" in a.files
    rec_dir = tmp_path / "rec"
    for name, blob in a.files.items():
        if name.startswith("recordings/"):
            (rec_dir / name).parent.mkdir(parents=True, exist_ok=True)
            (rec_dir / name).write_bytes(blob)
    for row in index.itertuples():
        blueprints = RrdReader(str(rec_dir / "recordings" / row.rrd)).blueprints()
        assert len(blueprints) == (row.kind != "train"), row.episode_id
    train_id = index[index["kind"] == "train"]["episode_id"].iloc[0]
    assert cli.main(["open", train_id, str(rec_dir)]) == 0
    off = p.model_copy(update={"recording": p.recording.model_copy(update={"enabled": False})})
    b = train_run(_spec(tmp_path / "b", vae_path), off, progress=False)
    assert not any(k.startswith("recordings/") for k in b.files)
    assert _deterministic(a.curve) == _deterministic(b.curve) and a.metrics == b.metrics


def _sleep_then(seconds: float, x: int) -> int:
    time.sleep(seconds)
    return x * x


def test_executors_return_results_in_job_order() -> None:
    seen: list[int] = []
    out = run_jobs(_sleep_then, [0.0, 0.0], 3, executor="sequential", on_result=seen.append)
    assert out == [9, 9] and seen == [9, 9]
    seen.clear()  # the slow first job ends last: results still in job order
    assert run_jobs(_sleep_then, [1.0, 0.0], 2, executor="local", on_result=seen.append) == [4, 4]


def _listening_sockets(open_one: bool) -> int:
    """How many listening TCP sockets this process holds (Linux /proc), after opening
    one itself when ``open_one``."""
    server = socket.socket() if open_one else None
    if server is not None:
        server.bind(("127.0.0.1", 0))
        server.listen()
    mine = set()
    for fd in Path("/proc/self/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            mine.add(target[8:-1])
    listening = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            cols = line.split()
            if cols[3] == "0A":  # TCP_LISTEN
                listening.add(cols[9])
    if server is not None:
        server.close()
    return len(mine & listening)


def test_the_local_executor_opens_no_listening_socket() -> None:
    # issue 19: Ray's private cluster listened on every interface; local workers do not
    # (the second job opens one itself, which the count must see)
    assert run_jobs(_listening_sockets, [False, True], executor="local") == [0, 1]


@pytest.mark.parametrize("executor", ["local", "ray"])
def test_executors_fan_out_two_seeds_like_sequential_runs(
    executor: str, tmp_path: Path, vae_path: Path
) -> None:
    ray_params = _params(seeds=[0, 1], executor=executor)
    cell = Cell(
        "highway",
        "taec",
        (0, 1),
        20,
        tmp_path / "runs",
        tmp_path / "summary",
        tmp_path / "ckpt",
        vae_path,
    )
    results = run_cell(cell, ray_params, address="local")
    assert [r.spec.seed for r in results] == [0, 1]
    for seed in (0, 1):
        d = tmp_path / "runs" / f"seed{seed}"
        assert {p.name for p in d.iterdir()} == {
            "curve.csv",
            "metrics.json",
            "timing.json",
            "model.zip",
            "recordings",
        }
        # the recordings came back from the worker as bytes and all read back
        assert cli.main(["verify", str(d)]) == 0
    # A worker process trains exactly what this process trains for the same seed.
    local = train_run(_spec(tmp_path / "local", vae_path, seed=1), _params(), progress=False)
    assert _deterministic(results[1].curve) == _deterministic(local.curve)
    summary = json.loads((tmp_path / "summary" / "metrics.json").read_text())
    assert summary["seeds"] == [0, 1] and set(summary["per_seed"]) == {"seed0", "seed1"}
    # the driver's commit travels with the job; the worker adds its machine
    code = json.loads((tmp_path / "runs/seed0/metrics.json").read_text())["provenance"]
    if code_provenance(REPO)["commit"] is not None:  # a git checkout
        # HEAD's or an ancestor's (a commit may land while the test runs)
        assert commit_in_history(REPO, code["commit"]) and len(code["commit"]) == 40
        assert isinstance(code["dirty"], bool)
    assert code["cpu_model"] == json.loads(
        (tmp_path / "runs/seed1/timing.json").read_text()
    )["provenance"]["cpu_model"]
    assert not (tmp_path / "ckpt" / "seed0").exists()  # removed once outputs are final
    assert not (tmp_path / "ckpt" / "seed0-recordings").exists()


def test_large_recordings_come_back_as_paths_and_are_linked_not_copied(tmp_path: Path) -> None:
    # Over the inline limit, a run returns its recordings' paths, not GBs of bytes through
    # Ray; the driver hard-links them into its outputs (no copy, no second GB on disk).
    rec = RunRecordings(tmp_path / "rec", _params().recording, {"scenario": "highway"})
    (tmp_path / "rec" / "a.mcap").write_bytes(b"x" * 1000)
    small, large = rec.files(inline_limit_bytes=10**6), rec.files(inline_limit_bytes=999)
    assert set(small) == set(large) >= {"recordings/a.mcap", "recordings/index.parquet"}
    assert all(isinstance(v, bytes) for v in small.values())
    assert all(isinstance(v, Path) for v in large.values())
    out = tmp_path / "out.mcap"
    place_file(large["recordings/a.mcap"], out)
    assert out.read_bytes() == b"x" * 1000 and os.stat(out).st_nlink == 2  # a hard link
    place_file(small["recordings/a.mcap"], tmp_path / "copy.mcap")
    assert (tmp_path / "copy.mcap").read_bytes() == b"x" * 1000


def test_a_recording_path_the_driver_cannot_see_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="not on this machine's disk.*train.storage"):
        place_file(tmp_path / "elsewhere.mcap", tmp_path / "out.mcap")
    assert not (tmp_path / "out.mcap").exists()


def test_mean_curve_averages_seeds() -> None:
    a = pd.DataFrame(
        {
            "iteration": [0, 10],
            "success_rate": [0.0, 1.0],
            "road_completion": [0.2, 0.4],
            "mean_return": [1.0, 3.0],
        }
    )
    b = a.assign(success_rate=[0.0, 0.0], road_completion=[0.4, 0.6], mean_return=[3.0, 5.0])
    m = mean_curve({0: a, 1: b})
    assert list(m["iteration"]) == [0, 10]
    assert list(m["success_rate"]) == [0.0, 0.5] and list(m["success_rate_std"]) == [0.0, 0.5]
    assert list(m["road_completion"]) == pytest.approx([0.3, 0.5])


def _stage_setup(tmp_path: Path, vae_path: Path, **train: object) -> tuple[Path, Path]:
    d = tiny_dict()
    d["train"].update(train)
    params = write_params(tmp_path / "params.yaml", d)
    data = tmp_path / "data"
    (data / "vae" / "T10_z5").mkdir(parents=True)
    (data / "vae" / "T10_z5" / "model.pt").write_bytes(vae_path.read_bytes())
    return params, data


def test_killed_run_resumes_from_its_checkpoint_exactly(tmp_path: Path, vae_path: Path) -> None:
    params, data = _stage_setup(tmp_path, vae_path, iterations=60, checkpoint_every=20)
    args = ["stages/train.py", "--scenario", "roundabout", "--method", "taec"]
    args += ["--params", str(params), "--data", str(data)]
    state = data / "checkpoints/train/roundabout/taec/seed0/state.json"
    proc = subprocess.Popen(
        [sys.executable, *args],
        cwd=REPO,
        env=dict(os.environ, PYTHONPATH=str(REPO)),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 300
        while not state.exists() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.2)
        assert state.exists(), "no checkpoint was written"
        os.kill(proc.pid, signal.SIGKILL)  # a real kill, mid-training
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    saved = json.loads(state.read_text())
    assert 20 <= saved["iterations"] < 60
    assert not (data / "runs/roundabout/taec").exists()

    r = run_stage(*args)
    assert r.returncode == 0, r.stdout + r.stderr
    assert f"resumed at {saved['iterations']}" in r.stdout
    curve = pd.read_csv(data / "runs/roundabout/taec/seed0/curve.csv")
    before = pd.DataFrame(saved["curve"])
    pd.testing.assert_frame_equal(
        curve.iloc[: len(before)][before.columns], before, check_dtype=False
    )
    assert curve["iteration"].iloc[-1] == 60 and curve["iteration"].is_monotonic_increasing
    assert curve["env_steps"].is_monotonic_increasing
    # CPU time goes on from the killed segment's, as wall time does
    assert curve["cpu_time_s"].is_monotonic_increasing and saved["cpu_time_s"] > 0
    timing = json.loads((data / "runs/roundabout/taec/seed0/timing.json").read_text())
    assert timing["resumed_from_iteration"] == saved["iterations"]
    assert timing["cpu_time_s"] >= saved["cpu_time_s"]
    assert timing["sharing_samples"] > saved["sharing"]["samples"]
    assert not state.parent.exists()
    # recordings: what the killed segment wrote after its checkpoint was dropped, then
    # recorded again; every evaluation appears exactly once and every file reads back
    index = pd.read_parquet(data / "runs/roundabout/taec/seed0/recordings/index.parquet")
    assert index["episode_id"].is_unique
    assert list(index[index["kind"] == "eval"]["iteration"]) == list(range(0, 61, 10))
    assert cli.main(["verify", str(data / "runs/roundabout/taec/seed0")]) == 0
    assert not (state.parent.parent / "seed0-recordings").exists()
    assert saved["at_episode_start"]  # one env, SAC: checkpoints wait for an episode start

    # Exact: the resumed run is the run it replaces (issue 17). An uninterrupted run of the
    # same params gives the same curve, metrics and recordings (Rerun's own ids and
    # timestamps aside: rrd sizes).
    ref = tmp_path / "ref"
    ref.mkdir()
    _, ref_data = _stage_setup(ref, vae_path, iterations=60, checkpoint_every=20)
    args_ref = [*args[:-1], str(ref_data)]
    assert run_stage(*args_ref).returncode == 0
    run, want = data / "runs/roundabout/taec/seed0", ref_data / "runs/roundabout/taec/seed0"
    drop = list(CLOCK_COLUMNS)
    pd.testing.assert_frame_equal(
        pd.read_csv(run / "curve.csv").drop(columns=drop),
        pd.read_csv(want / "curve.csv").drop(columns=drop),
    )
    assert (run / "metrics.json").read_bytes() == (want / "metrics.json").read_bytes()
    sizes = ["rrd_bytes"]  # Rerun stamps its own ids and times; MCAP is byte-exact
    got = pd.read_parquet(run / "recordings/index.parquet").drop(columns=sizes)
    pd.testing.assert_frame_equal(
        got, pd.read_parquet(want / "recordings/index.parquet").drop(columns=sizes)
    )


def test_stage_refuses_unknown_cells_and_bad_params(tmp_path: Path, vae_path: Path) -> None:
    params, data = _stage_setup(tmp_path, vae_path)

    def stage(name: str, *args: str) -> subprocess.CompletedProcess[str]:
        return run_stage(f"stages/{name}.py", *args, "--params", str(params), "--data", str(data))

    r = stage("train", "--scenario", "highway", "--method", "taec")
    assert r.returncode == 2 and "scenarios.names" in r.stderr and r.stdout == ""
    r = stage("ablation", "--horizon", "20", "--latent", "2")
    assert r.returncode == 2 and "ablation.horizons" in r.stderr and r.stdout == ""
    d = tiny_dict()
    d["train"]["executor"] = "dask"
    write_params(params, d)
    r = stage("train", "--scenario", "roundabout", "--method", "taec")
    assert r.returncode == 2 and "train.executor" in r.stderr and "'ray'" in r.stderr
    assert not (data / "runs").exists()


def test_an_inexact_resume_names_training_episodes_by_their_seeds(
    tmp_path: Path, vae_path: Path
) -> None:
    # Two envs: checkpoints fall mid-episode, so a resumed run starts each env's next
    # episode (resumable, not exact). The recorder must count on from the episode that
    # was in progress, so that "ep{n}" stays env 0's episode n (its seed), every k-th
    # episode is recorded and no name repeats.
    d = tiny_dict()
    d["scenarios"] = {"names": ["highway"], "preview_episodes": 1}
    d["train"].update(n_envs=2, checkpoint_every=10)
    every = d["recording"]["train_every_episodes"] = 3
    p = Params.model_validate(d)
    spec = _spec(tmp_path, vae_path)
    first = train_run(spec, p, progress=False)
    assert first.resumed_from_iteration == 0
    saved = json.loads((Path(spec.checkpoint_dir) / "state.json").read_text())
    assert not saved["at_episode_start"]
    # the case that tells: env 0 was in an episode that is not recorded
    assert saved["train_episode"][0] % every != 0, saved
    longer = RunSpec(spec.scenario, spec.method, spec.seed, 40, spec.checkpoint_dir, spec.vae)
    r = train_run(longer, p, progress=False)
    assert r.resumed_from_iteration >= 10
    index = pd.read_parquet(io.BytesIO(r.files["recordings/index.parquet"]))
    train = index[index["kind"] == "train"]
    assert train["iteration"].max() > r.resumed_from_iteration and train["episode_id"].is_unique
    assert (train["episode_index"] % every == 0).all()
    for n, seed in zip(train["episode_index"], train["episode_seed"], strict=True):
        assert seed == episode_seed(0, 0, int(n)), (n, seed)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_a_ray_address_where_nothing_answers_fails_at_once(tmp_path: Path, vae_path: Path) -> None:
    port = _free_port()
    for address in (f"127.0.0.1:{port}", f"ray://127.0.0.1:{port}"):
        with pytest.raises(ClusterUnreachable, match=f"127.0.0.1:{port}"):
            check_reachable(address, timeout_s=2.0)
    with socket.socket() as s:  # something listening passes
        s.bind(("127.0.0.1", 0))
        s.listen()
        check_reachable(f"127.0.0.1:{s.getsockname()[1]}", timeout_s=2.0)
    # the stage: a one-line error naming the address, exit 2, nothing written (Ray alone
    # would warn every 40 s and never return)
    params, data = _stage_setup(tmp_path, vae_path, executor="ray")
    env = dict(os.environ, PYTHONPATH=str(REPO), RAY_ADDRESS=f"127.0.0.1:{port}")
    args = ["stages/train.py", "--scenario", "roundabout", "--method", "taec"]
    start = time.monotonic()
    r = subprocess.run(
        [sys.executable, *args, "--params", str(params), "--data", str(data)],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2 and time.monotonic() - start < 60
    errors = [line for line in r.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and f"RAY_ADDRESS='127.0.0.1:{port}'" in errors[0], r.stderr
    assert not (data / "runs").exists()
