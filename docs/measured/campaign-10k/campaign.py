"""The issue-15 campaign on a small machine, in resumable pieces of one run each.

On a machine that can hold the whole grid for a day, the campaign is one command
(README, "The equal-budget campaign"):

    dvc exp run -n campaign-10k $(python docs/measured/campaign-10k/campaign.py flags)

This 2-core VM cannot: a session ends after 3 hours and takes everything outside git
with it, checkpoints included. So this script runs the same grid one ``(cell, seed)`` at
a time with the same stages and the same params, ``--workers`` at once, and copies each
finished run's small files (``curve.csv``, ``metrics.json``, ``timing.json``) into
``--results`` (this directory, in git). A later session skips what is there. The skill
library and the VAEs are rebuilt where they are needed; on CPU the same params give the
same bytes, so runs from different sessions share one skill space.

    python docs/measured/campaign-10k/campaign.py plan                # order + estimate
    python docs/measured/campaign-10k/campaign.py compare             # estimate vs measured
    python docs/measured/campaign-10k/campaign.py run --root /work/campaign \\
        --results /work/main/docs/measured/campaign-10k --until 15:30
    python docs/measured/campaign-10k/campaign.py partial --root /work/campaign  # see below
    python docs/measured/campaign-10k/campaign.py report              # aggregate stage
    python docs/measured/campaign-10k/campaign.py adopt --results R --source S  # see below
    python docs/measured/campaign-10k/campaign.py adopt-main --results R        # see below

``partial`` copies the evaluations so far of each run in flight (its checkpoint's
``state.json``) to ``--results/partial/``, before a session ends: those are the only
figures of an unfinished run that outlive the machine.

``adopt`` copies from another campaign's results the finished runs this one would
compute bit for bit (same run fingerprint: a baseline does not read the latent box),
and lists them in ``adopted.csv``. ``adopt-main --results R`` copies R's highway TaEc-RL
train runs into R's ablation cell of the main (T, z), which is the same run, once one
seed of it was computed both ways and matched.

Order: seed 0 of every train cell, then seed 1, then seed 2, then the ablation by seed,
so that the baselines never wait for the end. Run it in a ``git worktree`` on a fixed
commit; ``jobs.csv`` records each run's commit, start and wall time.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import csv
import datetime as dt
import fcntl
import json
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import yaml

from taec.layout import DataLayout
from taec.report.build import stage_figures

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[2]
PY = sys.executable

# The campaign's changes to params.yaml, as `dvc exp run -S` flags take them. Why each:
# - one gradient step per decision from one env: the authors' 1 per 50 decisions from 20
#   envs needs 5M simulator steps per TaEc-RL run (REFERENCE §2b), weeks here;
# - 10k iterations, evaluated every 1000 (the paper's schedule) on 20 episodes;
# - every 20th training episode recorded (evaluation episodes always are): under 10 GB;
# - budgets of the report that these runs reach;
# - the authors' skill top speed, 10 m/s (their decoder's clamp, REFERENCE §2b): at 15 m/s
#   TaEc-RL learned to race into the roundabout's ring, which no skill can follow at that
#   speed (docs/measured/protocol_probe/). It is the vehicle's limit for every method.
OVERRIDES: dict[str, object] = {
    "vehicle.speed_max_mps": 10.0,
    "speed_profile.v0_mps.max": 10.0,
    "speed_profile.v0_mps.count": 5,
    "speed_profile.v_end_mps.max": 10.0,
    "speed_profile.v_end_mps.count": 5,
    "diversity.v0_mps": [2.0, 5.0, 8.0],
    "train.iterations": 10_000,
    "train.eval_every": 1000,
    "train.n_envs": 1,
    "train.checkpoint_every": 1000,
    "methods.sac.train_freq": 1,
    "methods.sac.gradient_steps": 1,
    "ablation.iterations": 10_000,
    "recording.train_every_episodes": 20,
    "report.iteration_budgets": [2500, 5000, 10_000],
    "report.wall_time_budgets_s": [300, 600, 1200],
    "report.env_step_budgets": [10_000, 50_000, 100_000],
}

# Minutes per 10k-iteration run, two runs at once on this VM (README.md here): the first
# estimate from the probes' rates, then corrected by jobs.csv (highway, 2026-12-17:
# taec 34.5, sac_constant 33.3, flat_taec 17.6, sac 14.8, ppo ~29). T = 20 is estimated
# at twice T = 10's simulation. Used for the plan and for not starting a run that cannot
# end before --until.
MINUTES = {"taec": 35.0, "sac_constant": 35.0, "flat_taec": 18.0, "sac": 15.0, "ppo": 30.0}
MINUTES_PER_HORIZON = {1: 15.0, 10: 37.0, 20: 65.0}  # ablation cells (TaEc-RL, highway)


@dataclass(frozen=True)
class Job:
    """One seed of one cell: a train cell (scenario, method) or an ablation cell (T, z)."""

    kind: str
    scenario: str
    method: str
    seed: int
    horizon: int
    latent: int

    @property
    def name(self) -> str:
        """``train/highway/taec/seed0`` or ``ablation/T10_z3/seed0``."""
        if self.kind == "train":
            return f"train/{self.scenario}/{self.method}/seed{self.seed}"
        return f"ablation/T{self.horizon}_z{self.latent}/seed{self.seed}"

    @property
    def run_rel(self) -> Path:
        """The run's directory relative to a data root (:class:`taec.layout.DataLayout`)."""
        rel = DataLayout(Path())
        if self.kind == "train":
            return rel.runs(self.scenario, self.method) / f"seed{self.seed}"
        return rel.ablation(self.horizon, self.latent) / f"seed{self.seed}"

    @property
    def checkpoint_rel(self) -> Path:
        """Its checkpoint directory relative to its data root (holds ``state.json``)."""
        rel = DataLayout(Path())
        if self.kind == "train":
            return rel.train_checkpoints(self.scenario, self.method) / f"seed{self.seed}"
        return rel.ablation_checkpoints(self.horizon, self.latent) / f"seed{self.seed}"

    @property
    def stem(self) -> str:
        """``highway_taec_seed0`` or ``ablation_T10_z3_seed0``: its files' name in ``partial/``."""
        return self.name.removeprefix("train/").replace("/", "_")


def protocol(results: Path) -> tuple[dict[str, object], dict[str, float]]:
    """The campaign's overrides and minutes per run: :data:`OVERRIDES` and :data:`MINUTES`,
    updated by ``results/protocol.yaml`` (keys ``overrides`` and ``minutes``) if it exists,
    so that a campaign under another protocol is one small file beside its results."""
    overrides, minutes = dict(OVERRIDES), dict(MINUTES)
    extra = results / "protocol.yaml"
    if extra.is_file():
        doc = yaml.safe_load(extra.read_text()) or {}
        overrides.update(doc.get("overrides") or {})
        minutes.update(doc.get("minutes") or {})
    return overrides, minutes


def campaign_params(results: Path = HERE, base: Path = REPO / "params.yaml") -> dict:
    """params.yaml with the campaign's overrides (:func:`protocol`) applied (nested dict)."""
    p = yaml.safe_load(base.read_text())
    for key, value in protocol(results)[0].items():
        node = p
        *parents, leaf = key.split(".")
        for k in parents:
            node = node[k]
        node[leaf] = copy.deepcopy(value)
    return p


def jobs(p: dict) -> list[Job]:
    """Every run of the campaign, in launch order (module docstring)."""
    main_t, main_z = p["vae"]["main_horizon"], p["vae"]["main_latent_dim"]
    out = [
        Job("train", s, m, k, main_t, main_z)
        for k in p["train"]["seeds"]
        for s in p["scenarios"]["names"]
        for m in p["methods"]["names"]
    ]
    ab = p["ablation"]
    out += [
        Job("ablation", ab["scenario"], "taec", k, t, z)
        for k in ab["seeds"]
        for t in ab["horizons"]
        for z in ab["latent_dims"]
    ]
    return out


def _done(job: Job, results: Path) -> bool:
    return (results / job.run_rel / "curve.csv").is_file()


def _minutes(job: Job, results: Path = HERE) -> float:
    """Estimated minutes of ``job``: a ``scenario/method`` entry of the minutes
    (``highway/taec``: the highway simulates 3-4x slower a step than the roundabout) before
    a ``method`` one; ablation cells scale the TaEc-RL horizon table by their scenario's
    ``taec`` entry."""
    minutes = protocol(results)[1]
    if job.kind == "ablation":
        taec = minutes.get(f"{job.scenario}/taec", minutes.get("taec", MINUTES["taec"]))
        scale = taec / MINUTES["taec"]
        return scale * MINUTES_PER_HORIZON.get(job.horizon, 37.0 * job.horizon / 10)
    return minutes.get(f"{job.scenario}/{job.method}", minutes.get(job.method, 37.0))


def flags(results: Path = HERE) -> str:
    """The ``-S`` flags of the one-command campaign."""

    def text(v: object) -> str:  # as DVC reads a -S value, YAML: null, not "None"
        return json.dumps(v).replace(" ", "") if isinstance(v, list | None) else str(v)

    return " ".join(f"-S '{k}={text(v)}'" for k, v in protocol(results)[0].items())


def cell_order(todo: list[Job]) -> list[Job]:
    """``todo`` with every seed of a cell before the next cell, cells in the order they
    first appear. A fresh machine rebuilds each VAE it needs (minutes of a core each,
    while the other worker waits for it), so a session that finishes cells builds fewer of
    them than one that takes seed 0 of every cell. Only for cells that nothing waits on,
    such as the ablation."""
    cells: dict[tuple[str, str, str, int, int], list[Job]] = {}
    for j in todo:
        cells.setdefault((j.kind, j.scenario, j.method, j.horizon, j.latent), []).append(j)
    return [j for group in cells.values() for j in group]


def plan(results: Path, workers: int) -> None:
    """Print the remaining jobs in order and the expected wall time
    (:func:`_expected_minutes`: measured where the job's group has finished runs)."""
    todo = [j for j in jobs(campaign_params(results)) if not _done(j, results)]
    means = measured_means(results)
    minutes = {j: _expected_minutes(j, results, means) for j in todo}
    total = sum(minutes.values())
    for j in todo:
        print(f"{j.name:<40} ~{minutes[j]:.0f} min")
    print(
        f"{len(todo)} runs left, {total / 60:.1f} h of runs, ~{total / 60 / workers:.1f} h"
        f" with {workers} at once"
    )


def _group(job: Job) -> str:
    """The cell kind that :func:`compare` and :func:`measured_means` group ``job`` in:
    ``highway/taec`` for a train run, ``ablation/T20`` for an ablation run."""
    return f"{job.scenario}/{job.method}" if job.kind == "train" else f"ablation/T{job.horizon}"


def _measured_minutes(job: Job, results: Path) -> float | None:
    """The finished ``job``'s training time in minutes (``timing.json``'s ``wall_time_s``,
    summed over a resumed run's pieces), or None while it is not finished."""
    timing = results / job.run_rel / "timing.json"
    if not _done(job, results) or not timing.is_file():
        return None
    return float(json.loads(timing.read_text())["wall_time_s"]) / 60


def measured_means(results: Path) -> dict[str, float]:
    """Mean measured minutes of the finished runs in each :func:`_group`."""
    runs: dict[str, list[float]] = {}
    for j in jobs(campaign_params(results)):
        if (m := _measured_minutes(j, results)) is not None:
            runs.setdefault(_group(j), []).append(m)
    return {k: sum(v) / len(v) for k, v in runs.items()}


def _expected_minutes(job: Job, results: Path, means: dict[str, float]) -> float:
    """The minutes to expect of ``job``: its group's measured mean (``means``, from
    :func:`measured_means`) once a run of the group has finished, else the :func:`_minutes`
    estimate (a resumed run too: it errs long). On campaign-c4 the estimate was about 2x
    short for T = 1 (:func:`compare`), so the --until guard, which used it alone, let such
    runs start too late."""
    return means.get(_group(job), _minutes(job, results))


def compare(results: Path) -> list[dict[str, object]]:
    """Estimate against measurement for every finished run in ``results``, grouped by
    :func:`_group`: runs, the :func:`_minutes` estimate and the measured training time
    (:func:`_measured_minutes`), both in minutes, and their ratio. Prints a table and
    returns its rows; the last row, ``all``, sums them."""
    groups: dict[str, list[float]] = {}
    for j in jobs(campaign_params(results)):
        if (measured := _measured_minutes(j, results)) is None:
            continue
        g = groups.setdefault(_group(j), [0, 0.0, 0.0])
        g[0] += 1
        g[1] += _minutes(j, results)
        g[2] += measured
    n, est, meas = (sum(g[i] for g in groups.values()) for i in range(3))
    rows: list[dict[str, object]] = [
        {
            "group": k,
            "runs": int(g[0]),
            "estimate_min": g[1],
            "measured_min": g[2],
            "ratio": g[2] / g[1] if g[1] else float("nan"),
        }
        for k, g in [*groups.items(), ("all", [n, est, meas])]
    ]
    print(f"{'group':<26}{'runs':>5}{'estimate [min]':>16}{'measured [min]':>16}{'ratio':>7}")
    for r in rows:
        print(
            f"{r['group']:<26}{r['runs']:>5}{r['estimate_min']:>16.0f}"
            f"{r['measured_min']:>16.0f}{r['ratio']:>7.2f}"
        )
    return rows


def _write_params(p: dict, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(p, sort_keys=False))
    return path


def _stage_env() -> dict[str, str]:
    """The stages' environment: this checkout's ``taec`` first on the path. ``python
    stages/x.py`` puts ``stages/``, not the checkout, on ``sys.path``, so in a worktree
    that borrows another checkout's venv the editable install would import that
    checkout's ``taec`` instead (it did, until 2026-12-18: see README.md here).

    OpenMP threads wait passively (``OMP_WAIT_POLICY=PASSIVE``) unless the caller chose
    otherwise: the VAE stage trains on ``vae.cpu_threads`` (2) threads while the other
    worker's run keeps a core busy, and by default a waiting thread spins for its
    descheduled partner. On 2026-12-23 a T10_z3 build so spun beside two runs, 4 s an
    epoch becoming 1-6 min; passive waiting gives the same model bytes (checked on
    T1_z2), since the thread count, not the wait, fixes the arithmetic."""
    return {"OMP_WAIT_POLICY": "PASSIVE", **os.environ, "PYTHONPATH": str(REPO)}


def _stage(args: list[str], log: Path) -> None:
    with log.open("a") as fh:
        subprocess.run(
            [PY, *args],
            cwd=REPO,
            env=_stage_env(),
            check=True,
            stdout=fh,
            stderr=subprocess.STDOUT,
        )


def _prerequisites(p: dict, needed: set[tuple[int, int]], root: Path, results: Path) -> None:
    """Raw trajectories, the libraries and the VAEs the jobs need, in the data layout under
    ``root/shared``; their ``metrics.json`` go to ``results`` for the report, and so do
    the main (T, z)'s figures (:func:`taec.report.build.stage_figures`: Fig. 3 and 9)."""
    shared, params = DataLayout(root / "shared"), _write_params(p, root / "params.yaml")
    log = root / "prerequisites.log"

    def build(target: Path, stage: str, *args: object) -> None:  # once: skip what exists
        if not target.is_file():
            argv = [f"stages/{stage}.py", *map(str, args), "--params", str(params)]
            _stage([*argv, "--data", str(shared.root)], log)

    build(shared.raw_trajectories, "generate")
    for t in sorted({t for t, _ in needed}):
        build(shared.library(t) / "skills.parquet", "library", "--horizon", t)
    for t, z in sorted(needed):
        build(shared.vae_model(t, z), "vae", "--horizon", t, "--latent", z)
        _keep(shared.vae(t, z) / "metrics.json", results / f"vae/T{t}_z{z}/metrics.json")
    for t in sorted({t for t, _ in needed}):
        _keep(shared.library(t) / "metrics.json", results / f"library/T{t}/metrics.json")
    main = (p["vae"]["main_horizon"], p["vae"]["main_latent_dim"])
    if main in needed:
        for src in stage_figures(shared, *main):
            _keep(src, results / src.relative_to(shared.root))


def _scenarios(p: dict, root: Path, results: Path) -> None:
    """The careful driver and the follower on the campaign's scenarios (the ceiling)."""
    params, log, shared = root / "params.yaml", root / "prerequisites.log", root / "shared"
    for name in p["scenarios"]["names"]:
        out = results / f"scenarios/{name}/summary.json"
        if not out.is_file():
            argv = ["stages/scenario.py", "--name", name, "--params", str(params)]
            _stage([*argv, "--data", str(shared)], log)
            _keep(DataLayout(shared).scenario(name) / "summary.json", out)


@contextlib.contextmanager
def _claim(job: Job, root: Path) -> Iterator[bool]:
    """Yield True while this process holds ``job``'s lock file under ``root/claims/``, False
    if another runner holds it. An OS lock (flock), not a marker file: it ends with the
    process that holds it, so a killed runner leaves no stale claim behind."""
    path = root / "claims" / f"{job.stem}.lock"
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            yield False
            return
        try:
            yield True
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def _keep(src: Path, dest: Path) -> None:
    dest.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(src, dest)


def _run_job(job: Job, p: dict, root: Path, results: Path) -> float:
    """Run one job with its stage; copy its small files to ``results``; return wall [s]."""
    q = copy.deepcopy(p)
    q["train" if job.kind == "train" else "ablation"]["seeds"] = [job.seed]
    q["train"]["executor"] = "sequential"  # one seed per process: no Ray cluster needed
    params = _write_params(q, root / f"params_seed{job.seed}.yaml")
    data = root / f"seed{job.seed}"  # one data root per seed: a stage replaces a cell's dir
    data.mkdir(parents=True, exist_ok=True)
    for d in ("vae", "library"):
        link = data / d
        if not link.exists():
            link.symlink_to(root / "shared" / d)
    log = root / "logs" / (job.name.replace("/", "_") + ".log")
    log.parent.mkdir(parents=True, exist_ok=True)
    if job.kind == "train":
        args = ["stages/train.py", "--scenario", job.scenario, "--method", job.method]
    else:
        args = ["stages/ablation.py", "--horizon", str(job.horizon), "--latent", str(job.latent)]
    t0 = time.time()
    _stage([*args, "--params", str(params), "--data", str(data)], log)
    wall = time.time() - t0
    _copy_run(data / job.run_rel, results / job.run_rel)
    return wall


def _copy_run(src: Path, dest: Path) -> None:
    """A finished run's small files, the ones the results keep in git."""
    dest.mkdir(parents=True, exist_ok=True)
    for name in ("curve.csv", "metrics.json", "timing.json"):
        shutil.copyfile(src / name, dest / name)


# Keys params.yaml gained after some campaign's runs, at the values that leave every run
# as it was before the key existed: a campaign recorded without them still matches today's
# params, and its runner (on the old commit) can resume.
NEW_KEYS_AS_BEFORE: dict[str, object] = {
    "methods.sac.lr_final": None,  # null: the constant lr that every earlier run used
    "methods.sac.lr_decay_start": 5000,  # not read while lr_final is null
    "methods.sac.lr_decay_end": 10_000,
    "vae.latent_squash": "none",  # the decoder reads the latent itself, as every run did
}
_ABSENT = object()


def _differences(a: object, b: object, key: str = "") -> list[str]:
    """Dotted keys where two nested params dicts differ. A key of :data:`NEW_KEYS_AS_BEFORE`
    that one side lacks and the other holds at its listed value is no difference."""
    if isinstance(a, dict) and isinstance(b, dict):
        return [
            d
            for k in sorted(set(a) | set(b), key=str)
            for d in _differences(
                a.get(k, _ABSENT), b.get(k, _ABSENT), f"{key}.{k}" if key else str(k)
            )
        ]
    if key in NEW_KEYS_AS_BEFORE and _ABSENT in (a, b):
        held = b if a is _ABSENT else a
        return [] if held == NEW_KEYS_AS_BEFORE[key] else [key]
    return [] if a == b else [key]


def _same_params_as_before(p: dict, recorded: Path) -> None:
    """Refuse to add runs made under other params to those already in ``results``."""
    if not recorded.is_file():
        return
    diff = _differences(yaml.safe_load(recorded.read_text()), p)
    if diff:
        raise SystemExit(
            f"campaign params differ from {recorded} at {', '.join(diff[:5])}: the runs"
            " there were made under those; use another --results to start a new campaign"
        )


def _commit() -> str:
    out = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"],
        cwd=REPO,
        capture_output=True,
        text=True,
        check=True,
    )
    return out.stdout.strip()


def next_time_of_day(hh_mm: str, now: dt.datetime) -> dt.datetime:
    """The first moment at ``hh_mm`` (24-hour clock) after ``now``: today's, or
    tomorrow's when today's has passed (``--until 00:35`` at 22:09 means after midnight)."""
    h, m = map(int, hh_mm.split(":"))
    at = now.replace(hour=h, minute=m, second=0, microsecond=0)
    return at if at > now else at + dt.timedelta(days=1)


def run(
    root: Path,
    results: Path,
    workers: int,
    until: str | None,
    limit: int | None,
    scenarios: bool = True,
    only: list[str] | None = None,
    by_cell: bool = False,
) -> None:
    """Run the remaining jobs in order, ``workers`` at once, none expected
    (:func:`_expected_minutes`) to end past ``until`` (HH:MM);
    with ``scenarios``, measure the reference drivers first, beside the first jobs; with
    ``only``, just the jobs whose name contains one of them (``roundabout/taec``); with
    ``by_cell``, in :func:`cell_order`."""
    p = campaign_params(results)
    todo = [
        j for j in jobs(p) if not _done(j, results) and (not only or any(o in j.name for o in only))
    ]
    todo = (cell_order(todo) if by_cell else todo)[: limit or None]
    deadline = next_time_of_day(until, dt.datetime.now()) if until else None
    results.mkdir(parents=True, exist_ok=True)
    _same_params_as_before(p, results / "params.yaml")
    lock = threading.Lock()  # one prerequisite build at a time; each job waits for its own
    ledger_lock = threading.Lock()  # apart: a finished run's row must not wait for a build
    _write_params(p, results / "params.yaml")
    ledger = results / "jobs.csv"

    means = measured_means(results)  # at launch: what this runner finishes is not counted

    def work(job: Job) -> None:
        start = dt.datetime.now()
        expected = dt.timedelta(minutes=_expected_minutes(job, results, means))
        if deadline and start + expected > deadline:
            print(f"skip {job.name}: would not end before {until}", flush=True)
            return
        # the to-do list was fixed at launch: another runner on this root may have finished
        # the job since, or be running it now
        with _claim(job, root) as mine:
            if not mine or _done(job, results):
                why = "another runner has it" if not mine else "finished meanwhile"
                print(f"skip {job.name}: {why}", flush=True)
                return
            with lock:
                _prerequisites(p, {(job.horizon, job.latent)}, root, results)
            start = dt.datetime.now()
            commit = _commit()  # at each start: the worktree may move to a bit-identical commit
            print(f"start {job.name} at {start:%H:%M}", flush=True)
            try:
                wall = _run_job(job, p, root, results)
            except subprocess.CalledProcessError as err:  # the others go on; its log says why
                print(f"FAILED {job.name} (exit {err.returncode}): see {root / 'logs'}", flush=True)
                return
        print(f"done  {job.name} in {wall / 60:.1f} min", flush=True)
        row = {
            "job": job.name,
            "commit": commit,
            "start": f"{start:%Y-%m-%d %H:%M}",
            "wall_s": round(wall),
            "workers": workers,
        }
        with ledger_lock:
            _append(ledger, row)

    _write_params(p, root / "params.yaml")
    with ThreadPoolExecutor(max_workers=workers) as pool:
        ceiling = pool.submit(_scenarios, p, root, results) if scenarios else None
        list(pool.map(work, todo))
        if ceiling is not None:
            ceiling.result()


def partial(root: Path, results: Path) -> list[Path]:
    """Write the curve of every unfinished run with a checkpoint to
    ``results/partial/<stem>_curve_to<iteration>.csv`` (the evaluations so far, from its
    ``state.json``), and delete the partial curves of finished runs and older ones of
    the same run. Returns the curves written."""
    out_dir = results / "partial"
    written = []
    for job in jobs(campaign_params(results)):
        old = sorted(out_dir.glob(f"{job.stem}_curve_to*.csv"))
        state = root / f"seed{job.seed}" / job.checkpoint_rel / "state.json"
        curve = [] if _done(job, results) or not state.is_file() else _curve(state)
        new = out_dir / f"{job.stem}_curve_to{curve[-1]['iteration']}.csv" if curve else None
        for f in old:
            if f != new:
                f.unlink()
        if new is not None:
            out_dir.mkdir(parents=True, exist_ok=True)
            with new.open("w", newline="") as fh:
                w = csv.DictWriter(fh, fieldnames=list(curve[0]))
                w.writeheader()
                w.writerows(curve)
            written.append(new)
            print(f"{job.name:<40} to {curve[-1]['iteration']}: {new}")
    return written


def adopt(results: Path, source: Path) -> list[Job]:
    """Copy into ``results`` each finished run of the campaign ``source`` that this
    campaign still lacks and would compute the same: same seed, cell and budget, and
    the same :func:`~taec.methods.run.run_fingerprint`, which hashes only the params the
    run's method reads (SAC ignores the latent box). Only methods without the VAE: a
    skill method's fingerprint holds the VAE's bytes, which git does not keep. Each one
    is listed in ``results/adopted.csv`` with its source, commit, start and wall time
    (``jobs.csv`` lists the runs this campaign computed). Returns the jobs adopted."""
    from taec.methods.registry import method_spec
    from taec.methods.run import RunSpec, run_fingerprint
    from taec.params import load_params

    ours, theirs = (load_params(d / "params.yaml") for d in (results, source))
    ledger = {r["job"]: r for r in _rows(source / "jobs.csv")}
    taken = []
    for job in jobs(campaign_params(results)):
        if job.kind != "train" or _done(job, results) or not _done(job, source):
            continue
        if method_spec(job.method).needs_vae or job.name not in ledger:
            continue
        spec = RunSpec(job.scenario, job.method, job.seed, 0, "")
        same = run_fingerprint(spec, ours) == run_fingerprint(spec, theirs)
        if not same or ours.train.iterations != theirs.train.iterations:
            print(f"not {job.name}: {source} ran it under other params")
            continue
        _copy_run(source / job.run_rel, results / job.run_rel)
        _append(
            results / "adopted.csv", {"job": job.name, "source": source.name, **ledger[job.name]}
        )
        taken.append(job)
        print(f"adopted {job.name} from {source}")
    return taken


def adopt_main_setting(results: Path) -> list[Job]:
    """Copy this campaign's train runs of TaEc-RL on the ablation's scenario into the
    ablation cell of the main (T, z) (``vae.main_horizon``, ``vae.main_latent_dim``), seed
    for seed, where that cell still lacks them. Both stages run the same
    :func:`~taec.methods.experiment.run_cell` on the same VAE file, spec and params, so the
    ablation run is the train run. Only once one seed was computed both ways and matched
    (:func:`_same_run`): that seed is the proof, and without it nothing is copied. Each copy
    is listed in ``results/adopted.csv`` with the train run's ledger row. Returns the jobs
    adopted."""
    p = campaign_params(results)
    t, z, ab = p["vae"]["main_horizon"], p["vae"]["main_latent_dim"], p["ablation"]
    if ab["scenario"] not in p["scenarios"]["names"] or "taec" not in p["methods"]["names"]:
        return []
    if t not in ab["horizons"] or z not in ab["latent_dims"]:
        return []
    if ab["iterations"] != p["train"]["iterations"]:
        print(f"not T{t}_z{z}: the ablation's budget is not the train runs'")
        return []
    every = jobs(p)
    cell = [j for j in every if j.kind == "ablation" and (j.horizon, j.latent) == (t, z)]
    train = {
        j.seed: j
        for j in every
        if j.kind == "train" and j.method == "taec" and j.scenario == ab["scenario"]
    }
    pairs = [(a, train[a.seed]) for a in cell if a.seed in train]
    ledger = {r["job"]: r for r in _rows(results / "jobs.csv")}
    witnesses = [
        a for a, tr in pairs if a.name in ledger and _done(tr, results) and _done(a, results)
    ]
    if not witnesses:
        print(f"not T{t}_z{z}: no seed computed both ways yet, so nothing shows they match")
        return []
    for a, tr in pairs:
        if a in witnesses and not _same_run(results / a.run_rel, results / tr.run_rel):
            print(f"not T{t}_z{z}: {a.name} differs from {tr.name}")
            return []
    taken = []
    for a, tr in pairs:
        if _done(a, results) or not _done(tr, results) or tr.name not in ledger:
            continue
        _copy_run(results / tr.run_rel, results / a.run_rel)
        when = {k: v for k, v in ledger[tr.name].items() if k != "job"}
        _append(results / "adopted.csv", {"job": a.name, "source": tr.name, **when})
        taken.append(a)
        print(f"adopted {a.name} from {tr.name} (witness: {witnesses[0].name})")
    return taken


def _same_run(a: Path, b: Path) -> bool:
    """Whether two finished runs computed the same: equal ``metrics.json`` but for its
    ``provenance`` (the commit and machine, which differ between campaigns), and equal
    ``curve.csv`` in every column but ``wall_time_s`` and ``cpu_time_s``, which time the
    machine."""

    def metrics(run: Path) -> dict[str, object]:
        m = json.loads((run / "metrics.json").read_text())
        return {k: v for k, v in m.items() if k != "provenance"}

    if metrics(a) != metrics(b):
        return False

    clocks = ("wall_time_s", "cpu_time_s")

    def untimed(run: Path) -> list[dict[str, str]]:
        return [{k: v for k, v in r.items() if k not in clocks} for r in _rows(run / "curve.csv")]

    return untimed(a) == untimed(b)


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


def _append(path: Path, row: dict[str, object]) -> None:
    new = not path.is_file()
    with path.open("a", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(row))
        if new:
            w.writeheader()
        w.writerow(row)


def _curve(state: Path) -> list[dict]:
    return json.loads(state.read_text()).get("curve") or []


def report(results: Path) -> None:
    """The aggregate stage on the committed curves (missing runs are named, not skipped).

    Its params are this checkout's params.yaml with the campaign's overrides, in a file of
    their own: ``results/params.yaml`` records what the runs ran under and is ``run``'s to
    write, so a checkout with a newer key (at a default that changes nothing) can report on
    a campaign without making its runner refuse to resume."""
    with tempfile.TemporaryDirectory() as tmp:
        params = _write_params(campaign_params(results), Path(tmp) / "params.yaml")
        argv = ["stages/aggregate.py", "--params", str(params), "--data", str(results)]
        argv += ["--out", str(results / "report")]
        subprocess.run([PY, *argv], cwd=REPO, env=_stage_env(), check=True)


def main() -> None:
    """Command line (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    commands = ["plan", "compare", "run", "partial", "report", "flags", "adopt", "adopt-main"]
    ap.add_argument("command", choices=commands)
    ap.add_argument("--root", type=Path, default=Path("/work/campaign"))
    ap.add_argument("--results", type=Path, default=HERE)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--until", default=None, help="HH:MM: start no run that would end later")
    ap.add_argument("--limit", type=int, default=None, help="at most this many runs")
    ap.add_argument("--no-scenarios", action="store_true", help="skip the reference drivers")
    ap.add_argument("--only", nargs="*", default=None, help="jobs whose name contains one")
    ap.add_argument("--source", type=Path, help="adopt: the other campaign's results")
    ap.add_argument("--by-cell", action="store_true", help="run: every seed of a cell first")
    a = ap.parse_args()
    if a.command == "plan":
        plan(a.results, a.workers)
    elif a.command == "compare":
        compare(a.results)
    elif a.command == "flags":
        print(flags(a.results))
    elif a.command == "partial":
        partial(a.root, a.results)
    elif a.command == "adopt":
        if a.source is None:
            ap.error("adopt needs --source: the results of the campaign to adopt runs from")
        adopt(a.results, a.source)
    elif a.command == "adopt-main":
        adopt_main_setting(a.results)
    elif a.command == "run":
        run(a.root, a.results, a.workers, a.until, a.limit, not a.no_scenarios, a.only, a.by_cell)
    else:
        report(a.results)


if __name__ == "__main__":
    main()
