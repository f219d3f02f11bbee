"""The plan before the run (issue 44 §3): stages, runs, CPU-hours, wall time and disk from
the committed rate table, and the estimate against the measured runs."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from taec.layout import DataLayout
from taec.methods.run import RunSpec
from taec.params import Params, load_params
from taec.plan import RateTable, compare, make_plan, stage_names
from taec.profiles import resolve_profile
from tests.helpers import REPO

C4 = REPO / "docs/measured/campaign-c4"


def test_the_plans_stages_are_dvcs() -> None:
    r = subprocess.run(
        [sys.executable, "-m", "dvc", "stage", "list", "--name-only"],
        cwd=REPO,
        capture_output=True,
        text=True,
        check=True,
    )
    assert stage_names(load_params(REPO / "params.yaml")) == r.stdout.split()


def test_a_run_scales_with_iterations_and_its_simulation_with_decisions() -> None:
    rates = RateTable.load()
    published = load_params(REPO / "params.yaml")
    authors = Params.model_validate(
        resolve_profile("authors", REPO / "params.yaml", REPO / "profiles")
    )
    spec = RunSpec("highway", "taec", 0, 10_000, "/x/ckpt/train/highway/taec/seed0")
    row = rates.rows[("run", "train/highway/taec")]
    assert abs(rates.run_minutes("train", spec, published) - 10 * row.minutes) < 1e-9
    # one update per 50 decisions: learning as before, 50x the simulation per iteration
    sim = row.env_steps_per_iteration * 1000 * 10.0 / 60_000  # type: ignore[operator]
    expected = 10 * (row.minutes - sim + 50 * sim)
    assert abs(rates.run_minutes("train", spec, authors) - expected) < 1e-6


def test_up_to_date_stages_count_zero_and_pending_runs_do_not(tmp_path: Path) -> None:
    params = load_params(REPO / "params.yaml")
    layout = DataLayout(tmp_path / "data")  # no VAE, no run: every run is to do
    rates = RateTable.load()
    plan = make_plan(params, layout, REPO / "dvc.yaml", set(), rates, workers=2)
    grid = next(s for s in plan.stages if s.stage == "grid")
    assert all(s.minutes == 0 for s in plan.stages if s.stage != "grid")
    assert grid.runs == grid.runs_total == 81 and not grid.up_to_date
    assert plan.wall_hours < plan.cpu_hours  # two at once
    everything = make_plan(params, layout, REPO / "dvc.yaml", None, rates, workers=2)
    assert everything.cpu_hours > plan.cpu_hours
    assert "81 runs" in everything.render()


def test_compare_on_the_campaign_the_rates_came_from_is_one() -> None:
    params = load_params(REPO / "params.yaml")  # campaign-c4's protocol (tests/test_drift.py)
    text = compare(params, DataLayout(C4), REPO / "dvc.yaml", RateTable.load())
    last = text.splitlines()[-1].split()
    assert last[0] == "all" and last[1] == "81"
    assert abs(float(last[-1]) - 1.0) < 0.01, text


def test_compare_update_writes_the_measured_rates(tmp_path: Path) -> None:
    table = tmp_path / "rates.csv"
    table.write_bytes((REPO / "taec/rates.csv").read_bytes())
    rates = RateTable.load(table)
    rates.rows[("run", "train/highway/sac")].minutes = 99.0  # a wrong estimate
    params = load_params(REPO / "params.yaml")
    text = compare(params, DataLayout(C4), REPO / "dvc.yaml", rates, update=True)
    assert f"updated {table}" in text
    row = RateTable.load(table).rows[("run", "train/highway/sac")]
    assert abs(row.minutes - 2.2) < 0.05 and row.runs == 3  # campaign-c4's 3 seeds
    assert row.source.startswith("taec.plan compare --update: wall time")  # no CPU time


def test_the_status_names_a_checkpointed_run_partial(tmp_path: Path) -> None:
    from taec.grid import grid_cells, grid_runs

    params = load_params(REPO / "params.yaml")
    layout = DataLayout(tmp_path / "data")
    cells = [c for c in grid_cells(params, layout, REPO / "dvc.yaml") if c.cell.vae_path is None]
    ckpt = cells[0].cell.checkpoint_root / "seed1"
    ckpt.mkdir(parents=True)
    (ckpt / "state.json").write_text('{"iterations": 3000}')
    runs = grid_runs(cells[:1], params, layout)
    assert [(r.spec.seed, r.state, r.resume_iteration) for r in runs] == [
        (0, "todo", 0),
        (1, "partial", 3000),
        (2, "todo", 0),
    ]


def test_a_scenario_stage_scales_with_its_reference_episodes() -> None:
    rates = RateTable.load()
    params = load_params(REPO / "params.yaml")
    fewer = params.model_copy(
        update={"scenarios": params.scenarios.model_copy(update={"reference_episodes": 10})}
    )
    assert rates.row_per("scenario") == "reference episode"
    full, small = (rates.stage_minutes("scenario@highway", p) for p in (params, fewer))
    assert abs(full / small - params.scenarios.reference_episodes / 10) < 1e-9
