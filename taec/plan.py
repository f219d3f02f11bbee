"""The plan before the run: what ``dvc repro`` will do, what it costs, and afterwards how
the estimate compared with the measurement.

    python -m taec.plan                     # params.yaml: stages, runs, CPU-hours, wall, disk
    python -m taec.plan --profile quick     # the same for a profile (profiles/quick.yaml)
    python -m taec.plan compare [--update]  # the runs' timing.json against the estimate
    python -m taec.plan status              # every run of the grid: done, waiting, partial, to do

The estimate comes from :data:`RATES`, a committed table of measured rates (``rates.csv``
beside this module): minutes per 1k iterations for each scenario x method and ablation
setting, minutes per stage or per VAE epoch for the other stages, each row naming the
machine and the runs it was measured on. Stages that DVC finds up to date count zero, and
so do runs the grid has trained already (:mod:`taec.grid`).

A run's minutes scale with its iterations, and its simulation share with the decisions it
collects per iteration: a row measured at one update per decision, applied to the
authors' one update per 50 decisions, keeps its learning time and multiplies its
simulation time (``env_steps_per_iteration`` x :data:`SIM_MS_PER_STEP`) by 50.
"""

from __future__ import annotations

import argparse
import csv
import heapq
import json
import os
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from taec.layout import DataLayout
from taec.methods.run import RunSpec
from taec.params import Params
from taec.provenance import machine_provenance

__all__ = ["RATES", "Rate", "RateTable", "StagePlan", "Plan", "make_plan", "stage_names"]

RATES = Path(__file__).with_name("rates.csv")
"""The committed table of measured rates (module docstring)."""

SIM_MS_PER_STEP = {"highway": 10.0, "roundabout": 2.3, "intersection": 7.4}
"""Simulation cost per 0.1-s step under the route follower [ms], the share of a run's
minutes that scales with the decisions it collects (issue 45, measured 2026-12-24)."""

_FIELDS = [
    "kind",
    "key",
    "minutes",
    "per",
    "env_steps_per_iteration",
    "disk_mb",
    "runs",
    "machine",
    "measured",
    "source",
]


@dataclass
class Rate:
    """One row of the rate table: ``minutes`` per ``per`` (``1k iterations``, ``stage``
    or ``epoch``) on ``machine``; ``disk_mb`` per the same unit."""

    kind: str
    key: str
    minutes: float
    per: str
    env_steps_per_iteration: float | None
    disk_mb: float
    runs: int
    machine: str
    measured: str
    source: str


def _decisions_per_iteration(method: str, params: Params) -> float:
    """Decisions a learner collects per gradient step: SAC ``train_freq * n_envs /
    gradient_steps``, PPO ``batch_size / n_epochs`` (its epochs reuse each rollout)."""
    if method == "ppo":
        ppo = params.methods.ppo_for(method)
        return ppo.batch_size / ppo.n_epochs
    sac = params.methods.sac_for(method)
    return sac.train_freq * params.train.n_envs / sac.gradient_steps


@dataclass
class RateTable:
    """The rows of :data:`RATES`, by ``(kind, key)``."""

    rows: dict[tuple[str, str], Rate]
    path: Path = RATES

    @classmethod
    def load(cls, path: Path = RATES) -> RateTable:
        """Read the table at ``path``."""
        rows = {}
        with path.open(newline="") as fh:
            for r in csv.DictReader(fh):
                e = r["env_steps_per_iteration"]
                rate = Rate(
                    r["kind"],
                    r["key"],
                    float(r["minutes"]),
                    r["per"],
                    float(e) if e else None,
                    float(r["disk_mb"] or 0),
                    int(r["runs"] or 0),
                    r["machine"],
                    r["measured"],
                    r["source"],
                )
                rows[(rate.kind, rate.key)] = rate
        return cls(rows, path)

    def save(self, path: Path | None = None) -> Path:
        """Write the table (sorted by kind and key) to ``path`` or where it was read."""
        out = path or self.path
        tmp = out.with_name(f".{out.name}.tmp")
        with tmp.open("w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=_FIELDS, lineterminator="\n")
            w.writeheader()
            for (_, _), r in sorted(self.rows.items(), key=lambda kv: (kv[0][0] != "run", kv[0])):
                row = dict(r.__dict__)
                row["env_steps_per_iteration"] = (
                    "" if r.env_steps_per_iteration is None else r.env_steps_per_iteration
                )
                w.writerow(row)
        os.replace(tmp, out)
        return out

    @staticmethod
    def run_row(kind: str, spec: RunSpec) -> str:
        """The row key of a run: ``train/highway/taec``, or ``ablation/T10_z5`` (the name
        of its cell's checkpoint directory)."""
        if kind == "train":
            return f"train/{spec.scenario}/{spec.method}"
        return f"ablation/{Path(spec.checkpoint_dir).parent.name}"

    def _run_rate(self, kind: str, spec: RunSpec) -> Rate | None:
        return self.rows.get(("run", self.run_row(kind, spec)))

    def run_minutes(self, kind: str, spec: RunSpec, params: Params) -> float:
        """Expected minutes of ``spec`` on one core (module docstring): its row's minutes
        per 1k iterations, its simulation share rescaled to ``params``' decisions per
        iteration (the rows were measured at one). A run with no row takes the mean of
        the rows of its method."""
        rate = self._run_rate(kind, spec)
        if rate is None:
            same = [
                r
                for (k, key), r in self.rows.items()
                if k == "run" and key.endswith(f"/{spec.method}")
            ]
            same = same or [r for (k, _), r in self.rows.items() if k == "run"]
            minutes = sum(r.minutes for r in same) / len(same)
            steps = sum(r.env_steps_per_iteration or 0 for r in same) / len(same)
        else:
            minutes, steps = rate.minutes, rate.env_steps_per_iteration or 0.0
        sim = steps * 1000 * SIM_MS_PER_STEP.get(spec.scenario, 10.0) / 60_000  # min per 1k
        learn = max(minutes - sim, 0.1 * minutes)
        # the rows' own decisions per iteration: SAC's 1; PPO's batch / epochs shows in
        # its env steps per iteration (one step a decision)
        measured = steps if spec.method == "ppo" and steps > 0 else 1.0
        scale = _decisions_per_iteration(spec.method, params) / measured
        return spec.iterations / 1000 * (learn + sim * scale)

    def run_disk_mb(self, kind: str, spec: RunSpec) -> float:
        """Expected disk of ``spec``'s outputs [MB] (recordings, mostly)."""
        rate = self._run_rate(kind, spec)
        return (rate.disk_mb if rate else 9.0) * spec.iterations / 1000

    def stage_minutes(self, stage: str, params: Params) -> float:
        """Expected minutes of a stage that is not a run: its row's minutes per stage, per
        VAE epoch (``vae.epochs``) or per reference episode of a scenario stage
        (``scenarios.reference_episodes``)."""
        base, _, item = stage.partition("@")
        key = {"vae": f"vae/T{item.split('-')[0]}", "train": "collect", "ablation": "collect"}
        rate = self.rows.get(("stage", key.get(base, base))) or self.rows.get(("stage", base))
        if rate is None and base == "vae":
            rate = self.rows.get(("stage", "vae/T10"))
        if rate is None:
            return 1.0
        per = {"epoch": params.vae.epochs, "reference episode": params.scenarios.reference_episodes}
        return rate.minutes * per.get(rate.per, 1)

    def row_per(self, key: str) -> str:
        """What a stage row's minutes are per (``stage``, ``epoch``, ``reference episode``)."""
        return self.rows[("stage", key)].per

    def stage_disk_mb(self, stage: str) -> float:
        """Expected disk of a stage's outputs [MB]."""
        base = stage.split("@", 1)[0]
        if base == "vae":
            return 5.0
        rate = self.rows.get(("stage", base))
        return rate.disk_mb if rate else 0.0


def stage_names(params: Params) -> list[str]:
    """The DVC stages of ``params`` in dvc.yaml's order, as ``dvc stage list`` names
    them (``library@10``, ``vae@10-5``, ``train@highway-taec``, ``ablation@10-5``)."""
    p = params
    return [
        "generate",
        *(f"library@{t}" for t in p.library.horizons),
        *(f"vae@{t}-{z}" for t in p.library.horizons for z in p.vae.latent_dims),
        *(f"scenario@{s}" for s in p.scenarios.names),
        "grid",
        *(f"train@{s}-{m}" for s in p.scenarios.names for m in p.methods.names),
        *(f"ablation@{t}-{z}" for t in p.ablation.horizons for z in p.ablation.latent_dims),
        "aggregate",
    ]


def dvc_changed(repo: Path) -> set[str] | None:
    """The stages ``dvc status`` finds changed in ``repo``'s workspace (params.yaml as it
    is), or None when DVC cannot tell (not a DVC repository, DVC missing)."""
    try:
        r = subprocess.run(
            [sys.executable, "-m", "dvc", "status", "--json"],
            cwd=repo,
            capture_output=True,
            text=True,
            timeout=600,
        )
    except (OSError, subprocess.TimeoutExpired):
        return None
    if r.returncode != 0:
        return None
    try:
        return set(json.loads(r.stdout or "{}"))
    except ValueError:
        return None


def _tracked_params(definitions: dict[str, Any], stage: str, doc: dict[str, Any]) -> dict[str, Any]:
    """The values of the params a stage instance tracks (``train@highway-taec``), from
    dvc.yaml's ``stages`` (``definitions``)."""
    from taec.grid import lookup, resolve

    base, _, rest = stage.partition("@")
    definition = definitions[base]
    item: dict[str, Any] = {}
    if rest and "matrix" in definition:
        item = dict(
            zip(definition["matrix"], rest.split("-", len(definition["matrix"]) - 1), strict=False)
        )
    out = {}
    for key in definition.get("params", []):
        name = resolve(key, item, doc)
        try:
            out[name] = lookup(doc, name)
        except (KeyError, TypeError):
            out[name] = None
    return out


def _profile_changed(dvc_yaml: Path, stages: list[str], base: Params, run: Params) -> set[str]:
    """The stages whose tracked params differ between ``base`` (params.yaml) and ``run``."""
    import yaml

    definitions = yaml.safe_load(dvc_yaml.read_text())["stages"]
    a, b = base.model_dump(mode="json"), run.model_dump(mode="json")
    return {
        s
        for s in stages
        if _tracked_params(definitions, s, a) != _tracked_params(definitions, s, b)
    }


@dataclass
class StagePlan:
    """One stage of the plan: its runs to train (grid stage), CPU minutes, disk [MB]."""

    stage: str
    up_to_date: bool
    runs: int = 0
    runs_total: int = 0
    minutes: float = 0.0
    disk_mb: float = 0.0
    run_minutes: list[float] = field(default_factory=list)


@dataclass
class Plan:
    """What ``dvc repro`` will do: stages, and the wall time at ``workers`` runs at once."""

    stages: list[StagePlan]
    workers: int
    machine: str

    @property
    def cpu_hours(self) -> float:
        """CPU-hours of everything out of date (one core per run or stage)."""
        return sum(s.minutes for s in self.stages) / 60

    @property
    def wall_hours(self) -> float:
        """Wall hours: the stages one after another, the grid's runs ``workers`` at once
        (longest first onto the least loaded worker)."""
        total = 0.0
        for s in self.stages:
            if s.run_minutes:
                loads = [0.0] * max(1, self.workers)
                for m in sorted(s.run_minutes, reverse=True):
                    heapq.heapreplace(loads, loads[0] + m)
                total += max(loads)
            else:
                total += s.minutes
        return total / 60

    @property
    def disk_gb(self) -> float:
        """Disk the out-of-date stages write [GB]."""
        return sum(s.disk_mb for s in self.stages) / 1024

    def render(self) -> str:
        """The plan as text: one line per stage group, then the totals."""
        groups: dict[str, list[StagePlan]] = {}
        for s in self.stages:
            groups.setdefault(s.stage.split("@", 1)[0], []).append(s)
        lines = [f"{'stage':<12}{'to run':>9}{'runs':>12}{'CPU-h':>8}{'disk GB':>9}"]
        for name, ss in groups.items():
            todo = [s for s in ss if not s.up_to_date]
            runs = (
                f"{sum(s.runs for s in ss)}/{sum(s.runs_total for s in ss)}"
                if name == "grid"
                else ""
            )
            lines.append(
                f"{name:<12}{len(todo):>4} of {len(ss):<3}{runs:>11}"
                f"{sum(s.minutes for s in ss) / 60:>8.2f}{sum(s.disk_mb for s in ss) / 1024:>9.2f}"
            )
        lines.append(
            f"total: {sum(not s.up_to_date for s in self.stages)} of {len(self.stages)} stages,"
            f" {sum(s.runs for s in self.stages)} runs, {self.cpu_hours:.1f} CPU-hours,"
            f" ~{self.wall_hours:.1f} h wall at {self.workers} run(s) at once,"
            f" {self.disk_gb:.1f} GB"
        )
        lines.append(f"rates: {self.machine}")
        return "\n".join(lines)


def make_plan(
    params: Params,
    layout: DataLayout,
    dvc_yaml: Path,
    changed: set[str] | None,
    rates: RateTable,
    workers: int,
) -> Plan:
    """The plan for ``params``: ``changed`` names the out-of-date stages (None: all), and
    the grid counts only the runs it has not trained (:func:`taec.grid.grid_runs`)."""
    from taec.grid import grid_cells, grid_runs

    out = []
    stages = stage_names(params)
    for name in stages:
        up = changed is not None and name not in changed
        sp = StagePlan(name, up)
        if name == "grid":
            cells = grid_cells(params, layout, dvc_yaml)
            for gc in cells:
                try:
                    runs = grid_runs([gc], params, layout)
                    pending = [
                        (r.spec, 1 - r.resume_iteration / r.spec.iterations)
                        for r in runs
                        if r.state in ("todo", "partial")
                    ]
                    sp.runs_total += len(runs)
                except FileNotFoundError:  # its VAE is not built yet: every run is to do
                    specs = _specs_without_vae(gc.cell, params)
                    pending = [(s, 1.0) for s in specs]
                    sp.runs_total += len(specs)
                for spec, share in pending:
                    m = rates.run_minutes(gc.kind, spec, params) * share
                    sp.run_minutes.append(m)
                    sp.disk_mb += rates.run_disk_mb(gc.kind, spec) * share
                sp.runs += len(pending)
            sp.minutes = sum(sp.run_minutes)
            sp.up_to_date = sp.runs == 0
        elif not up:
            sp.minutes = rates.stage_minutes(name, params)
            sp.disk_mb = rates.stage_disk_mb(name)
        out.append(sp)
    machines = sorted({r.machine.split(";")[0] for r in rates.rows.values()})
    return Plan(out, workers, "; ".join(machines))


def _specs_without_vae(cell: Any, params: Params) -> list[RunSpec]:
    """The cell's run specs with no VAE bytes (the plan reads only their budgets)."""
    from dataclasses import replace

    return replace(cell, vae_path=None).specs(params.train.storage)


def _measured_minutes(timing: dict[str, Any]) -> tuple[float, str]:
    """A run's measured minutes and what they are: its CPU time (user + system, every
    thread) where ``timing.json`` has it, else its wall time."""
    if timing.get("cpu_time_s") is not None:
        return float(timing["cpu_time_s"]) / 60, "CPU time"
    return float(timing["wall_time_s"]) / 60, "wall time"


def compare(
    params: Params, layout: DataLayout, dvc_yaml: Path, rates: RateTable, update: bool = False
) -> str:
    """Estimate against measurement for every finished run under ``layout`` (its
    ``timing.json``), grouped by rate row: runs, estimated and measured minutes, ratio.
    With ``update``, each group's row takes the measured minutes per 1k iterations and
    env steps per iteration (when the runs collected one decision per iteration, the
    protocol the rows are in), the machine's CPU model and today's date, and the table is
    saved. Returns the table as text."""
    import datetime as dt

    from taec.grid import grid_cells

    groups: dict[str, list[tuple[float, float, float, float, str]]] = {}
    for gc in grid_cells(params, layout, dvc_yaml):
        for spec in _specs_without_vae(gc.cell, params):
            timing_path = gc.cell.run_dir / f"seed{spec.seed}" / "timing.json"
            if not timing_path.is_file():
                continue
            timing = json.loads(timing_path.read_text())
            measured, what = _measured_minutes(timing)
            estimate = rates.run_minutes(gc.kind, spec, params)
            iters = float(timing.get("iterations") or spec.iterations)
            steps = float(timing.get("env_steps") or 0) / iters if iters else 0.0
            row = (estimate, measured, iters, steps, what)
            groups.setdefault(rates.run_row(gc.kind, spec), []).append(row)
    lines = [f"{'group':<30}{'runs':>5}{'estimate [min]':>16}{'measured [min]':>16}{'ratio':>7}"]
    tot_e = tot_m = 0.0
    n = 0
    cpu = machine_provenance()["cpu_model"] or "CPU model unknown"
    for key, rows in sorted(groups.items()):
        e, m = sum(r[0] for r in rows), sum(r[1] for r in rows)
        tot_e, tot_m, n = tot_e + e, tot_m + m, n + len(rows)
        lines.append(
            f"{key:<30}{len(rows):>5}{e:>16.1f}{m:>16.1f}{m / e if e else float('nan'):>7.2f}"
        )
        method = key.split("/")[-1] if key.startswith("train/") else "taec"
        one_per_decision = (
            method == "ppo" or abs(_decisions_per_iteration(method, params) - 1) < 1e-9
        )
        if update and one_per_decision:
            per_1k = sum(r[1] for r in rows) / sum(r[2] for r in rows) * 1000
            steps = sum(r[3] for r in rows) / len(rows)
            old = rates.rows.get(("run", key))
            rates.rows[("run", key)] = Rate(
                "run",
                key,
                round(per_1k, 3),
                "1k iterations",
                round(steps, 2),
                old.disk_mb if old else 9.0,
                len(rows),
                f"{cpu}; {_workers(params)} run(s) at once",
                f"{dt.date.today():%Y-%m-%d}",
                f"taec.plan compare --update: {rows[0][4]} of {len(rows)} run(s)",
            )
    ratio = tot_m / tot_e if tot_e else float("nan")
    lines.append(f"{'all':<30}{n:>5}{tot_e:>16.1f}{tot_m:>16.1f}{ratio:>7.2f}")
    if update:
        lines.append(f"updated {rates.save()}")
    return "\n".join(lines)


def _workers(params: Params) -> int:
    return params.train.workers or max(1, (os.cpu_count() or 1) // params.train.cpus_per_run)


def _load(params_path: Path, profile: str | None, profiles_dir: Path) -> tuple[Params, Params]:
    """(params.yaml, the params the run uses: params.yaml or it with ``profile``)."""
    from taec.params import load_params

    base = load_params(params_path)
    if profile is None:
        return base, base
    from taec.profiles import resolve_profile

    return base, Params.model_validate(resolve_profile(profile, params_path, profiles_dir))


def main(argv: list[str] | None = None) -> int:
    """Command line (module docstring); returns the exit code."""
    from taec.params import ParamsError

    ap = argparse.ArgumentParser(prog="python -m taec.plan", description=__doc__.splitlines()[0])
    ap.add_argument("command", nargs="?", default="plan", choices=["plan", "compare", "status"])
    ap.add_argument("--params", type=Path, default=Path("params.yaml"))
    ap.add_argument("--profile", default=None, help="a file of profiles/ (quick, smoke, authors)")
    ap.add_argument("--profiles-dir", type=Path, default=Path("profiles"))
    ap.add_argument("--data", type=Path, default=Path("data"))
    ap.add_argument("--dvc-yaml", type=Path, default=Path("dvc.yaml"))
    ap.add_argument(
        "--workers", type=int, default=None, help="runs at once (default: train.workers)"
    )
    ap.add_argument("--rates", type=Path, default=RATES)
    ap.add_argument("--update", action="store_true", help="compare: write the measured rates")
    a = ap.parse_args(argv)
    try:
        base, params = _load(a.params, a.profile, a.profiles_dir)
    except (ParamsError, ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    rates = RateTable.load(a.rates)
    layout = DataLayout(a.data)
    if a.command == "status":
        from taec.grid import grid_cells, grid_runs

        for r in grid_runs(grid_cells(params, layout, a.dvc_yaml), params, layout):
            extra = f" at {r.resume_iteration}" if r.state == "partial" else ""
            print(f"{r.name:<40} {r.state}{extra}")
        return 0
    if a.command == "compare":
        print(compare(params, layout, a.dvc_yaml, rates, update=a.update))
        return 0
    stages = stage_names(params)
    changed = dvc_changed(a.dvc_yaml.parent)
    if changed is not None and a.profile is not None:
        changed |= _profile_changed(a.dvc_yaml, stages, base, params)
    workers = a.workers or _workers(params)
    what = (
        f"profile {a.profile} (profiles/{a.profile}.yaml on {a.params})"
        if a.profile
        else str(a.params)
    )
    print(f"plan for {what}:")
    print(make_plan(params, layout, a.dvc_yaml, changed, rates, workers).render())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
