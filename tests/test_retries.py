"""A seed whose process dies is started again, from its checkpoint; the others carry on
(issue 19 §3): ``train.max_retries`` under the ``local`` and ``ray`` executors."""

from __future__ import annotations

import os
import signal
import threading
import time
from pathlib import Path

import psutil
import pytest

from taec.executor import JobCrashed, run_jobs
from taec.methods.experiment import Cell, run_cell
from taec.methods.run import _Workspace
from taec.params import Params
from taec.vae.model import SkillVAE, VaeConfig
from tests.helpers import tiny_dict

pytestmark = pytest.mark.slow


def _die_once(job: tuple[str, int]) -> int:
    """Job ``k`` writes ``done{k}``; job 1 kills its own process (SIGKILL) on its first try."""
    folder, k = Path(job[0]), job[1]
    marker = folder / f"tried{k}"
    if k == 1 and not marker.exists():
        marker.touch()
        os.kill(os.getpid(), signal.SIGKILL)
    (folder / f"done{k}").touch()
    return 10 * k


def _raise(job: int) -> int:
    raise ValueError(f"job {job} raised")


@pytest.mark.parametrize("executor", ["local", "ray"])
def test_a_job_whose_process_dies_is_retried_and_the_others_carry_on(
    executor: str, tmp_path: Path
) -> None:
    jobs = [(str(tmp_path / "a"), 0), (str(tmp_path / "a"), 1)]
    (tmp_path / "a").mkdir()
    assert run_jobs(_die_once, jobs, executor=executor, max_retries=1) == [0, 10]
    assert (tmp_path / "a/tried1").exists() and (tmp_path / "a/done1").exists()
    # no retry left: the job fails, with a clear error, after the other one finished
    (tmp_path / "b").mkdir()
    jobs = [(str(tmp_path / "b"), 0), (str(tmp_path / "b"), 1)]
    with pytest.raises(JobCrashed, match=r"died 1 time.*max_retries = 0"):
        run_jobs(_die_once, jobs, executor=executor, max_retries=0)
    assert (tmp_path / "b/done0").exists() and not (tmp_path / "b/done1").exists()


def test_an_exception_in_the_job_is_not_retried() -> None:
    with pytest.raises(ValueError, match="job 0 raised"):
        run_jobs(_raise, [0], executor="local", max_retries=3)


def _kill_when_checkpointed(
    state: Path, needle: str, killed: list[int], opened: list[str] | None = None
) -> None:
    """Wait for ``state`` (a seed's first checkpoint), then SIGKILL the worker process of
    this test process that has a file open whose path contains ``needle`` (appended to
    ``opened``)."""
    me = psutil.Process()
    deadline = time.monotonic() + 300
    while not state.exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    while not killed and time.monotonic() < deadline:
        for child in me.children(recursive=True):
            try:
                held = [f.path for f in child.open_files() if needle in f.path]
                if held:
                    child.send_signal(signal.SIGKILL)
                    killed.append(child.pid)
                    if opened is not None:
                        opened.extend(held)
                    break
            except psutil.Error:
                continue
        time.sleep(0.02)


def test_a_killed_seed_resumes_from_its_checkpoint_and_the_other_seed_finishes(
    tmp_path: Path,
) -> None:
    d = tiny_dict()
    d["scenarios"] = {"names": ["highway"], "preview_episodes": 1}
    d["train"].update(
        seeds=[0, 1], iterations=60, checkpoint_every=20, executor="local", max_retries=1
    )
    params = Params.model_validate(d)
    vae = tmp_path / "model.pt"
    SkillVAE(VaeConfig.from_params(params, 10, 5)).save(vae)
    cell = Cell(
        "highway", "taec", (0, 1), 60, tmp_path / "runs", tmp_path / "sum", tmp_path / "ckpt", vae
    )
    killed: list[int] = []
    # seed 1's worker holds its recordings open while it trains (recording is on)
    watcher = threading.Thread(
        target=_kill_when_checkpointed,
        args=(tmp_path / "ckpt/seed1/state.json", "seed1-recordings", killed),
        daemon=True,
    )
    watcher.start()
    results = run_cell(cell, params)
    watcher.join(timeout=5)
    assert killed, "seed 1's worker was never found and killed"
    by_seed = {r.spec.seed: r for r in results}
    assert by_seed[0].resumed_from_iteration == 0
    assert 20 <= by_seed[1].resumed_from_iteration < 60  # from its checkpoint, not from 0
    for r in results:
        assert r.curve[-1]["iteration"] == 60
        assert (tmp_path / f"runs/seed{r.spec.seed}/curve.csv").is_file()


def test_a_killed_seed_resumes_from_storage_in_a_fresh_scratch_directory(tmp_path: Path) -> None:
    # train.storage: the retried process starts with an empty scratch directory, as on
    # another node, and can only resume from the checkpoint published at the storage URI
    d = tiny_dict()
    d["scenarios"] = {"names": ["highway"], "preview_episodes": 1}
    d["train"].update(
        seeds=[1], iterations=60, checkpoint_every=20, executor="local", max_retries=1
    )
    d["train"]["storage"] = f"file://{tmp_path / 'store'}"
    params = Params.model_validate(d)
    vae = tmp_path / "model.pt"
    SkillVAE(VaeConfig.from_params(params, 10, 5)).save(vae)
    cell = Cell(
        "highway",
        "taec",
        (1,),
        60,
        tmp_path / "runs",
        tmp_path / "sum",
        tmp_path / "ckpt",
        vae,
        storage_key="checkpoints/train/highway/taec",
    )
    killed: list[int] = []
    opened: list[str] = []  # files of the killed try, in its scratch directory
    published = tmp_path / "store/checkpoints/train/highway/taec/seed1/latest.json"
    watcher = threading.Thread(
        target=_kill_when_checkpointed,
        args=(published, "taec-run-", killed, opened),
        daemon=True,
    )
    watcher.start()
    (result,) = run_cell(cell, params)
    watcher.join(timeout=5)
    assert killed, "the seed's worker was never found and killed"
    assert 20 <= result.resumed_from_iteration < 60
    assert result.curve[-1]["iteration"] == 60
    assert not (tmp_path / "ckpt").exists()  # nothing on the driver's checkpoint path
    assert not any(p.is_file() for p in (tmp_path / "store").rglob("*"))  # cleaned up
    # the killed try's scratch directory (no `finally` runs after SIGKILL) went too
    (spec,) = cell.specs(d["train"]["storage"])
    scratch = _Workspace.scratch_for(spec.checkpoint_dir)
    assert opened and all(Path(f).is_relative_to(scratch) for f in opened), opened
    assert not scratch.exists()
