"""The aggregate stage's library: synthetic runs with known curves give known tables."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from taec.params import Params
from taec.report import build_report, offline
from taec.report.claims import check_claims
from taec.report.figures import wall_time_unit
from taec.report.markdown import budget_markdown, final_markdown, protocol_line
from taec.report.runs import CellRuns, CellSpec, expected_cells, load_cell, seed_mean_curve
from taec.report.tables import (
    budget_table,
    final_table,
    threshold_table,
    value_at_budget,
    wilson_interval,
)
from tests.helpers import REPO, run_stage, tiny_dict, write_params

ITS = [0, 10, 20, 30]


def _curve(
    success: list[float],
    completion: list[float] | None = None,
    wall_per_it: float = 2.0,
    its: list[int] = ITS,
) -> pd.DataFrame:
    n = len(success)
    return pd.DataFrame(
        {
            "iteration": its[:n],
            "wall_time_s": [i * wall_per_it for i in its[:n]],
            "env_steps": [i * 10 for i in its[:n]],
            "success_rate": success,
            "road_completion": completion or [min(1.0, s + 0.1) for s in success],
            "crash_rate": [1.0 - s for s in success],
        }
    )


def _write(data: Path, rel: str, seed: int, curve: pd.DataFrame) -> None:
    d = data / rel / f"seed{seed}"
    d.mkdir(parents=True, exist_ok=True)
    curve.to_csv(d / "curve.csv", index=False)


def _params(**train: object) -> Params:
    d = tiny_dict()
    d["scenarios"]["names"] = ["highway", "roundabout"]
    d["methods"]["names"] = ["taec", "sac_constant"]
    d["train"].update({"seeds": [0, 1], "iterations": 30, **train})
    d["ablation"].update(
        {
            "scenario": "highway",
            "horizons": [10],
            "latent_dims": [2, 5],
            "seeds": [0],
            "iterations": 30,
        }
    )
    d["report"] = {
        "iteration_budgets": [10, 20, 100],
        "wall_time_budgets_s": [25, 1000],
        "success_thresholds": [0.6, 0.9],
        "final_window": 2,
    }
    return Params.model_validate(d)


@pytest.fixture
def synthetic(tmp_path: Path) -> Path:
    """highway/taec complete (2 seeds); highway/sac_constant: seed 0 partial, seed 1
    missing; roundabout: nothing; ablation: T10_z5 complete, T10_z2 missing."""
    data = tmp_path / "data"
    _write(data, "runs/highway/taec", 0, _curve([0.0, 0.5, 1.0, 1.0]))
    _write(data, "runs/highway/taec", 1, _curve([0.0, 0.7, 0.8, 1.0], wall_per_it=4.0))
    _write(data, "runs/highway/sac_constant", 0, _curve([0.0, 0.2, 0.4]))
    _write(data, "ablation/T10_z5", 0, _curve([0.0, 0.3, 0.6, 0.9]))
    return data


def _cells(data: Path) -> list[CellRuns]:
    return [load_cell(s) for s in expected_cells(_params(), data)]


def _cell(cells: list[CellRuns], name: str) -> CellRuns:
    return next(c for c in cells if c.spec.name == name)


def test_missing_and_partial_runs_are_named(synthetic: Path) -> None:
    cells = _cells(synthetic)
    taec, sacc = _cell(cells, "highway/taec"), _cell(cells, "highway/sac_constant")
    assert taec.missing == [] and taec.partial == {}
    assert sacc.missing == [1] and sacc.partial == {0: 20}
    problems = [p for c in cells for p in c.problems()]
    assert "train highway/sac_constant seed 1: missing" in problems
    assert "train highway/sac_constant seed 0: partial, at iteration 20 of 30" in problems
    for m in ("taec", "sac_constant"):
        for s in (0, 1):
            assert f"train roundabout/{m} seed {s}: missing" in problems
    assert "ablation T10_z2 seed 0: missing" in problems
    assert len(problems) == 2 + 4 + 1


def test_seed_mean_curve_and_bands(synthetic: Path) -> None:
    mean = seed_mean_curve(_cell(_cells(synthetic), "highway/taec"))
    assert list(mean["iteration"]) == ITS
    assert mean["success_rate"].tolist() == pytest.approx([0.0, 0.6, 0.9, 1.0])
    assert mean["success_rate_std"].tolist() == pytest.approx([0.0, 0.1, 0.1, 0.0])
    assert mean["success_rate_hi"].tolist() == pytest.approx([0.0, 0.7, 1.0, 1.0])  # clipped
    assert mean["wall_time_s"].tolist() == pytest.approx([0.0, 30.0, 60.0, 90.0])
    assert (mean["seeds"] == 2).all()


def test_budget_values_are_the_last_evaluation_at_or_before_the_budget() -> None:
    c = _curve([0.0, 0.5, 1.0, 1.0])
    assert value_at_budget(c, "iteration", 15) == {"success_rate": 0.5, "road_completion": 0.6}
    assert value_at_budget(c, "iteration", 30)["success_rate"] == 1.0  # type: ignore[index]
    assert value_at_budget(c, "iteration", 31) is None  # the run ended before the budget
    assert value_at_budget(c, "wall_time_s", 45)["success_rate"] == 1.0  # type: ignore[index]


def test_budget_tables_give_the_known_values(synthetic: Path) -> None:
    cells = _cells(synthetic)
    at = budget_table(cells, "iteration", [10, 20, 100], episodes=10).set_index(["cell", "budget"])
    assert at.loc[("highway/taec", 10), "success_mean"] == pytest.approx(0.6)
    assert at.loc[("highway/taec", 10), "success_std"] == pytest.approx(0.1)
    assert at.loc[("highway/taec", 20), "completion_mean"] == pytest.approx(0.95)
    assert at.loc[("highway/taec", 100), "seeds"] == 0  # beyond both runs: no value
    assert pd.isna(at.loc[("highway/taec", 100), "success_mean"])
    assert at.loc[("highway/sac_constant", 20), "seeds"] == 1  # seed 1 missing
    assert at.loc[("roundabout/taec", 10), "seeds"] == 0
    wall = budget_table(cells, "wall_time_s", [25, 1000], episodes=10).set_index(["cell", "budget"])
    # seed 0 (2 s/it): last eval <= 25 s is iteration 10 (0.5); seed 1 (4 s/it): iteration 0
    assert wall.loc[("highway/taec", 25), "success_mean"] == pytest.approx(0.25)
    assert wall.loc[("highway/taec", 1000), "seeds"] == 0
    steps = budget_table(cells, "env_steps", [100, 10**6], episodes=10)
    steps = steps.set_index(["cell", "budget"])
    assert steps.loc[("highway/taec", 100), "success_mean"] == pytest.approx(0.6)  # it 10
    assert steps.loc[("highway/taec", 10**6), "seeds"] == 0
    # 0.6 from 12 of 20 episodes: Wilson 95 % [0.387, 0.781]
    assert at.loc[("highway/taec", 10), "success_lo"] == pytest.approx(0.3866, abs=1e-3)
    assert at.loc[("highway/taec", 10), "success_hi"] == pytest.approx(0.7812, abs=1e-3)


def test_wilson_interval_known_values() -> None:
    lo, hi = wilson_interval(0, 20)
    assert lo == 0.0 and hi == pytest.approx(0.1611, abs=1e-4)  # no success in 20
    lo, hi = wilson_interval(20, 20)
    assert lo == pytest.approx(0.8389, abs=1e-4) and hi == 1.0
    lo, hi = wilson_interval(9, 10)
    assert (lo, hi) == pytest.approx((0.5958, 0.9821), abs=1e-4)
    assert all(np.isnan(wilson_interval(0, 0)))
    # one episode, a success: centre (1 + z^2/2) / (1 + z^2) = 0.6033, half-width
    # z / (1 + z^2) * sqrt(z^2 / 4) = 0.3967
    assert wilson_interval(1, 1) == pytest.approx((0.2065, 1.0), abs=1e-4)
    # more episodes, narrower interval
    assert np.diff(wilson_interval(30, 60)) < np.diff(wilson_interval(10, 20))


def test_final_and_thresholds(synthetic: Path) -> None:
    cells = _cells(synthetic)
    final = final_table(cells, window=2, episodes=10).set_index("cell")
    assert final.loc["highway/taec", "success_mean"] == pytest.approx(0.95)  # (1.0, 0.9)
    assert final.loc["highway/taec", "success_std"] == pytest.approx(0.05)
    assert final.loc["highway/taec", "final_iteration"] == 30
    assert final.loc["highway/taec", "wall_time_s"] == pytest.approx(90.0)
    assert final.loc["highway/taec", "best_success"] == pytest.approx(1.0)
    assert final.loc["highway/taec", "env_steps"] == pytest.approx(300)
    # 0.95 over 2 seeds x 2 evaluations x 10 episodes = 38 of 40
    assert final.loc["highway/taec", "success_lo"] == pytest.approx(wilson_interval(38, 40)[0])
    assert final.loc["highway/sac_constant", "final_iteration"] == 20
    # completion is success + 0.1 (at most 1): seed finals (1.0, 1.0) and (0.9, 1.0)
    assert final.loc["highway/taec", "completion_mean"] == pytest.approx(0.975)
    assert final.loc["highway/taec", "completion_std"] == pytest.approx(0.025)
    thr = threshold_table(cells, [0.6, 0.9])
    assert str(thr["iteration"].dtype) == "Int64"  # whole iterations, <NA> for never
    thr = thr.set_index(["cell", "threshold"])
    assert thr.loc[("highway/taec", 0.6), "iteration"] == 10  # seed mean exactly 0.6
    assert thr.loc[("highway/taec", 0.9), "iteration"] == 20
    assert thr.loc[("highway/taec", 0.9), "wall_time_s"] == pytest.approx(60.0)
    assert pd.isna(thr.loc[("highway/sac_constant", 0.6), "iteration"])  # never
    assert thr.loc[("highway/sac_constant", 0.6), "covered_iterations"] == 20
    assert thr.loc[("T10_z5", 0.9), "iteration"] == 30


def _claim_cell(scenario: str, method: str, success: list[float], every: int) -> CellRuns:
    its = [i * every for i in range(len(success))]
    spec = CellSpec("train", scenario, method, f"{scenario}/{method}", Path("."), (0,), its[-1])
    return CellRuns(spec, curves={0: _curve(success, its=its)})


def test_claims_verdicts_follow_the_measurements() -> None:
    train = [
        _claim_cell("highway", "taec", [0.0, 0.5, 0.9, 0.95, 1.0] + [1.0] * 20, 1000),
        _claim_cell("intersection", "taec", [0.0] * 11, 1000),  # 10k, never
        _claim_cell("roundabout", "taec", [0.0, 0.1, 0.2], 250),  # 500 iterations only
        _claim_cell("highway", "ppo", [0.0, 0.8, 0.1], 250),
        _claim_cell("highway", "sac", [0.0, 0.1, 0.0], 250),
    ]
    v = check_claims(train, [], window=3).set_index("claim")["verdict"]
    assert v["highway: TaEc-RL passes 90% success by ~10,000 iterations"] == "reproduced"
    assert v["intersection: TaEc-RL passes 90% success by ~10,000 iterations"] == "not reproduced"
    assert v["roundabout: TaEc-RL passes 60% success by ~10,000 iterations"] == "untested"
    assert v["highway: TaEc-RL converges to ~100% success"] == "reproduced"  # 24k iterations
    assert v["intersection: TaEc-RL converges to ~100% success"] == "untested"  # 10k < 20k
    # PPO's 80 % contradicts "stays below 50 %" at any budget
    assert v["highway: SAC and PPO on raw controls stay below 50% success"] == "not reproduced"
    assert v["roundabout: SAC and PPO on raw controls stay below 50% success"] == "untested"
    assert v["ablation: T = 10, z = 5 is the best setting"] == "untested"
    measured = check_claims(train, [], window=3).set_index("claim")["measured"]
    assert (
        "reached 90% at 2,000 iterations"
        in measured["highway: TaEc-RL passes 90% success by ~10,000 iterations"]
    )


def test_build_report_writes_every_output(synthetic: Path, tmp_path: Path) -> None:
    out = tmp_path / "report"
    summary = build_report(_params(), synthetic, out)
    for rel in (
        "REPORT.md",
        "summary.json",
        "tables/final.csv",
        "tables/final.md",
        "tables/at_iterations.md",
        "tables/at_wall_time.md",
        "tables/at_env_steps.md",
        "tables/to_threshold.md",
        "tables/claims.md",
        "tables/runs.csv",
        "figures/fig7_curves.png",
        "figures/fig10_ablation.png",
        "plots/highway/taec.csv",
        "plots/ablation/T10_z5.csv",
    ):
        assert (out / rel).is_file(), rel
    assert not (out / "plots/roundabout").exists()  # no runs: no curve, not an empty one
    report = (out / "REPORT.md").read_text()
    assert "train highway/sac_constant seed 1: missing" in report
    assert "| highway / TaEc-RL" in report and "0.95 ± 0.05" in report
    p = _params()
    protocol = protocol_line(p)
    assert f"{p.train.n_envs} env" in protocol and f"batch {p.methods.sac.batch_size}" in protocol
    assert f"on {p.train.eval_episodes} fixed episodes" in protocol
    assert report.count(protocol) >= 6  # the header and every table of runs
    for name in ("final", "at_iterations", "at_wall_time", "at_env_steps", "to_threshold"):
        assert (out / f"tables/{name}.md").read_text().startswith(protocol)
    assert "## Success / completion at environment-step budgets" in report
    on_disk = json.loads((out / "summary.json").read_text())
    assert on_disk == {k: v for k, v in summary.items() if k != "problems"}
    taec = on_disk["train"]["highway"]["taec"]
    assert taec["final_success_mean"] == 0.95 and taec["iterations_to_90pct"] == 20
    assert taec["final_success_wilson_lo"] < 0.95 < taec["final_success_wilson_hi"]
    assert on_disk["train"]["highway"]["sac_constant"]["iterations_to_60pct"] is None
    assert on_disk["runs"] == {"complete": 3, "partial": 1, "missing": 6}
    plot = pd.read_csv(out / "plots/highway/taec.csv")
    assert list(plot.columns) == [
        "iteration", "wall_time_s", "env_steps", "success_rate", "success_rate_lo",
        "success_rate_hi",
        "road_completion", "road_completion_lo", "road_completion_hi", "seeds",
    ]  # fmt: skip
    runs = pd.read_csv(out / "tables/runs.csv")
    assert (runs["status"] == "missing").sum() == 6


def test_corrupt_curve_is_an_error_not_a_missing_run(synthetic: Path) -> None:
    path = synthetic / "runs/highway/taec/seed0/curve.csv"
    pd.read_csv(path).drop(columns="success_rate").to_csv(path, index=False)
    with pytest.raises(ValueError, match="success_rate"):
        _cells(synthetic)


def test_stage_rejects_bad_params_before_touching_the_report(tmp_path: Path) -> None:
    report = tmp_path / "data/report"
    report.mkdir(parents=True)
    (report / "REPORT.md").write_text("previous")
    d = tiny_dict()
    d["report"]["success_thresholds"] = [0.6, 2.0]
    params = write_params(tmp_path / "params.yaml", d)
    r = run_stage("stages/aggregate.py", "--params", str(params), "--data", str(tmp_path / "data"))
    assert r.returncode == 2
    assert "report.success_thresholds" in r.stdout + r.stderr
    assert (report / "REPORT.md").read_text() == "previous"


def test_offline_template_inlines_the_libraries_and_configures_dvc(tmp_path: Path) -> None:
    subprocess.run(["git", "init", "-q"], cwd=tmp_path, check=True)
    subprocess.run([sys.executable, "-m", "dvc", "init", "-q"], cwd=tmp_path, check=True)
    path = tmp_path / ".dvc/tmp/offline_plots.html"
    assert offline.main(["template", str(path), "--configure"]) == 0
    html = path.read_text()
    assert html.count("{plot_divs}") == 1 and "{scripts}" not in html
    assert "window.vegaEmbed=" in html and "window.vegaLite=" in html
    assert "<script src" not in html and "cdn.jsdelivr" not in html
    local = (tmp_path / ".dvc/config.local").read_text()
    assert "html_template = tmp/offline_plots.html" in local
    assert offline.main(["template", str(tmp_path / "elsewhere.html"), "--configure"]) == 2
    # the committed band template reads the columns the report's plot CSVs have
    # (<y>_lo, <y>_hi beside <y>: success_rate_lo, road_completion_hi, ...)
    band = json.loads((REPO / ".dvc/plots/taec_band.json").read_text())
    calc = {t["as"]: t["calculate"] for t in band["transform"] if "calculate" in t}
    assert calc["lo"] == "toNumber(datum['<DVC_METRIC_Y>_lo'])"
    assert calc["hi"] == "toNumber(datum['<DVC_METRIC_Y>_hi'])"
    area = band["layer"][0]
    assert area["mark"]["type"] == "area" and area["encoding"]["y"]["field"] == "lo"
    assert area["encoding"]["y2"]["field"] == "hi"


def _ablation_cell(t: int, z: int, final: float) -> CellRuns:
    its = [i * 5000 for i in range(6)]  # to 25k: past the convergence bar
    spec = CellSpec("ablation", "highway", "taec", f"T{t}_z{z}", Path("."), (0,), its[-1], t, z)
    return CellRuns(spec, curves={0: _curve([0.0, 0.1, 0.2, final, final, final], its=its)})


def test_learning_mean_averages_the_seed_mean_after_iteration_zero() -> None:
    spec = CellSpec("ablation", "highway", "taec", "T10_z5", Path("."), (0, 1), 30, 10, 5)
    seeds = {0: _curve([0.5, 0.2, 0.4, 0.6]), 1: _curve([0.5, 0.4, 0.6, 0.8])}
    runs = CellRuns(spec, curves=seeds)  # seed means 0.5, 0.3, 0.5, 0.7 at 0, 10, 20, 30
    assert runs.learning_mean() == pytest.approx(0.5)  # (0.3 + 0.5 + 0.7) / 3, not the 0.5 at 0
    assert runs.learning_mean(20) == pytest.approx(0.4)
    assert np.isnan(CellRuns(spec, missing=[0, 1]).learning_mean())


def test_ablation_claims() -> None:
    # the paper's 3 x 3 grid; a curve 0.1, 0.2, f, f, f has the learning-curve mean (0.3 + 3f) / 5
    finals = {
        (1, 2): 0.1, (1, 5): 0.2, (1, 10): 0.1,  # means 12, 18, 12 %: T1 needs z5
        (10, 2): 0.7, (10, 5): 0.95, (10, 10): 0.6,  # 48, 63, 42 %: z5
        (20, 2): 0.3, (20, 5): 0.5, (20, 10): 0.8,  # 24, 36, 54 %: z10
    }  # fmt: skip
    cells = [_ablation_cell(t, z, f) for (t, z), f in finals.items()]
    v = check_claims([], cells, window=3).set_index("claim")["verdict"]
    assert v["ablation: T = 10, z = 5 is the best setting"] == "reproduced"  # 63 vs 54 %
    assert v["ablation: a horizon of 1 learns poorly"] == "reproduced"
    assert v["ablation: longer horizons need larger latents"] == "reproduced"  # z 5, 5, 10
    # 63 vs 60 %: ahead, but within a tie of T20 z10, so the ranking is only partly shown
    finals[(20, 10)] = 0.9
    cells = [_ablation_cell(t, z, f) for (t, z), f in finals.items()]
    claims = check_claims([], cells, window=3).set_index("claim")
    assert claims.loc["ablation: T = 10, z = 5 is the best setting", "verdict"] == "partly"
    assert claims.loc["ablation: T = 10, z = 5 is the best setting", "measured"].endswith(
        "; T10 z5 ties 1 other setting"
    )
    finals[(1, 5)], finals[(10, 5)] = 1.0, 0.9  # now T1 z5 (66 %) beats everything
    cells = [_ablation_cell(t, z, f) for (t, z), f in finals.items()]
    v = check_claims([], cells, window=3).set_index("claim")["verdict"]
    assert v["ablation: T = 10, z = 5 is the best setting"] == "partly"  # 60 vs 66 %
    assert v["ablation: a horizon of 1 learns poorly"] == "not reproduced"


def test_report_shows_the_careful_driver_as_the_ceiling(synthetic: Path, tmp_path: Path) -> None:
    ref = {
        "careful": {"success_rate": 0.98, "road_completion": 0.991, "episodes": 100},
        "follower": {"success_rate": 0.61, "road_completion": 0.8, "episodes": 100},
    }
    path = synthetic / "scenarios/highway/summary.json"
    path.parent.mkdir(parents=True)
    path.write_text(json.dumps({"reference_drivers": ref}))
    out = tmp_path / "report"
    summary = build_report(_params(), synthetic, out)
    # the summary is JSON for `dvc metrics`: a driver not measured is null, not NaN
    assert summary["ceiling"] == {
        "highway": {"careful_success": 0.98, "sighted_success": None, "follower_success": 0.61}
    }
    assert "NaN" not in (out / "summary.json").read_text()
    ceiling = pd.read_csv(out / "tables/ceiling.csv")
    # a summary from before the careful driver drove the evaluation seeds, and before the
    # sighted driver: blank there
    blank = [c for c in ceiling.columns if c.startswith("sighted_")]
    blank.append("careful_success_eval_seeds")
    assert len(blank) == 4 and ceiling[blank].isna().all().all()
    assert ceiling.drop(columns=blank).to_dict("records") == [
        {
            "scenario": "highway",
            "careful_success": 0.98,
            "careful_completion": 0.991,
            "follower_success": 0.61,
            "follower_completion": 0.8,
            "episodes": 100,
            "eval_episodes": 0,
        }
    ]
    ref["careful_on_eval_seeds"] = {"success_rate": 0.95, "road_completion": 1.0, "episodes": 20}
    ref["sighted"] = {"success_rate": 0.93, "road_completion": 0.97, "episodes": 100}
    ref["sighted_on_eval_seeds"] = {"success_rate": 0.9, "road_completion": 0.96, "episodes": 20}
    path.write_text(json.dumps({"reference_drivers": ref}))
    summary = build_report(_params(), synthetic, out)
    row = pd.read_csv(out / "tables/ceiling.csv").iloc[0]
    assert (row["careful_success_eval_seeds"], row["eval_episodes"]) == (0.95, 20)
    assert (row["sighted_success"], row["sighted_completion"]) == (0.93, 0.97)
    assert row["sighted_success_eval_seeds"] == 0.9
    assert summary["ceiling"]["highway"]["sighted_success"] == 0.93
    report = (out / "REPORT.md").read_text()
    assert "## The reachable ceiling" in report and "| highway    |              0.98 |" in report
    scenarios = _params().scenarios.names
    for name in scenarios:
        if name != "highway":
            assert any(
                p.startswith(f"ceiling {name}: no reference drivers") for p in summary["problems"]
            )


def test_wall_time_axes_read_in_minutes_or_hours() -> None:
    assert wall_time_unit(1200.0) == (60.0, "min")
    assert wall_time_unit(3 * 3600.0) == (60.0, "min")
    assert wall_time_unit(20 * 3600.0) == (3600.0, "h")


def test_protocol_line_names_a_late_learning_rate_decay() -> None:
    p = _params()
    assert "lr 0.0003;" in protocol_line(p)
    sac = p.methods.sac.model_copy(update={"lr_final": 3e-5})
    p = p.model_copy(update={"methods": p.methods.model_copy(update={"sac": sac})})
    line = protocol_line(p)
    assert "lr 0.0003 then linear to 3e-05 from 5,000 to 10,000 iterations;" in line


def _git_repo(path: Path) -> str:
    """A one-commit git checkout at ``path``; returns its commit."""
    path.mkdir()
    (path / "f").write_text("x\n")
    git = ["git", "-c", "user.name=t", "-c", "user.email=t@t", "-C", str(path)]
    for args in (["init", "-q"], ["add", "f"], ["commit", "-q", "-m", "c"]):
        subprocess.run([*git, *args], check=True, capture_output=True)
    out = subprocess.run([*git, "rev-parse", "HEAD"], check=True, capture_output=True, text=True)
    return out.stdout.strip()


def _timing(data: Path, rel: str, seed: int, commit: str, dirty: bool, others: int) -> None:
    prov = {
        "commit": commit,
        "dirty": dirty,
        "torch": "2.0.0",
        "stable_baselines3": "2.1.0",
        "highway_env": "1.8.2",
        "cpu_model": "Test CPU 9000",
        "python": "3.11.7",
    }
    timing = {"wall_time_s": 60.0, "provenance": prov, "other_runs_max": others}
    (data / rel / f"seed{seed}" / "timing.json").write_text(json.dumps(timing))


def test_the_runs_table_shows_provenance_and_wall_times_flag_shared_machines(
    synthetic: Path, tmp_path: Path
) -> None:
    head = _git_repo(tmp_path / "repo")
    _timing(synthetic, "runs/highway/taec", 0, head, dirty=False, others=2)
    _timing(synthetic, "runs/highway/taec", 1, "0" * 40, dirty=False, others=0)  # lost commit
    # a committed campaign's run: only its ledger names its commit and its runner's workers
    (synthetic / "jobs.csv").write_text(
        "job,commit,start,wall_s,workers\n"
        f"train/highway/sac_constant/seed0,{head[:7]},2026-12-21 22:55,60,1\n"
    )
    out = tmp_path / "report"
    build_report(_params(), synthetic, out, repo=tmp_path / "repo")
    runs = pd.read_csv(out / "tables/runs.csv").set_index(["cell", "seed"])
    taec0, taec1 = runs.loc[("highway/taec", 0)], runs.loc[("highway/taec", 1)]
    assert (taec0["commit"], taec0["code"], taec0["other_runs_max"]) == (head[:7], "recorded", 2)
    assert (taec0["torch"], taec0["cpu_model"]) == ("2.0.0", "Test CPU 9000")
    assert taec1["code"] == "code not recorded"
    sacc = runs.loc[("highway/sac_constant", 0)]
    assert (sacc["code"], sacc["other_runs_max"]) == ("recorded, tree unknown", 0)
    assert sacc["provenance_from"] == "jobs.csv" and pd.isna(sacc["torch"])
    assert runs.loc[("T10_z5", 0), "code"] == "unknown"  # nothing recorded
    assert pd.isna(runs.loc[("highway/sac_constant", 1), "commit"])  # missing run
    md = (out / "tables/runs.md").read_text()
    assert "| Test CPU 9000 |" in md.replace("  ", " ") or "Test CPU 9000" in md
    assert "not recorded" in md
    wall = (out / "tables/at_wall_time.md").read_text()
    assert "| highway / TaEc-RL †" in wall  # a seed had 2 other runs beside it
    assert "| highway / SAC-constant " in wall and "SAC-constant †" not in wall  # workers 1
    assert "| T10_z5 ?" in wall  # its sharing is not recorded
    assert "†: at least one seed" in wall
    final = (out / "tables/final.md").read_text()
    assert "min †" in final
    # a commit listed as lost reads "code not recorded" even when git has it, with its reason
    (synthetic / "unrecorded_commits.yaml").write_text(f"{head[:7]}: rebuilt, did not match\n")
    build_report(_params(), synthetic, out, repo=tmp_path / "repo")
    runs = pd.read_csv(out / "tables/runs.csv").set_index(["cell", "seed"])
    assert runs.loc[("highway/taec", 0), "code"] == "code not recorded"
    assert f"- `{head[:7]}`: rebuilt, did not match" in (out / "REPORT.md").read_text()


def test_the_report_needs_no_git(
    synthetic: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    _timing(synthetic, "runs/highway/taec", 0, "1" * 40, dirty=False, others=0)
    out = tmp_path / "report"
    build_report(_params(), synthetic, out, repo=tmp_path)  # not a checkout
    runs = pd.read_csv(out / "tables/runs.csv").set_index(["cell", "seed"])
    assert runs.loc[("highway/taec", 0), "code"] == "unknown"
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))  # no git executable at all
    build_report(_params(), synthetic, tmp_path / "report2", repo=REPO)
    runs = pd.read_csv(tmp_path / "report2/tables/runs.csv").set_index(["cell", "seed"])
    assert runs.loc[("highway/taec", 0), "code"] == "unknown"


def test_success_against_cpu_time_and_runs_that_did_not_record_it(synthetic: Path) -> None:
    for seed, per_it in ((0, 3.0), (1, 5.0)):
        path = synthetic / "runs/highway/taec" / f"seed{seed}" / "curve.csv"
        c = pd.read_csv(path)
        c["cpu_time_s"] = c["iteration"] * per_it  # CPU 3 and 5 s per iteration
        c.to_csv(path, index=False)
    cells = _cells(synthetic)
    t = budget_table(cells, "cpu_time_s", [35, 1000], episodes=10).set_index(["cell", "budget"])
    # seed 0 at <= 35 CPU-s: iteration 10 (30 s), 0.5; seed 1: iteration 0 (0 s), 0.0
    assert t.loc[("highway/taec", 35), "success_mean"] == pytest.approx(0.25)
    assert t.loc[("highway/taec", 35), "recorded"] == 2
    assert t.loc[("highway/taec", 1000), "seeds"] == 0  # past both runs' ends: n/a
    assert t.loc[("highway/sac_constant", 35), "recorded"] == 0  # no cpu_time_s column
    assert value_at_budget(_curve([0.0, 1.0]), "cpu_time_s", 0) is None
    final = final_table(cells, window=2, episodes=10).set_index("cell")
    assert final.loc["highway/taec", "cpu_time_s"] == pytest.approx((90 + 150) / 2)
    assert np.isnan(final.loc["highway/sac_constant", "cpu_time_s"])
    expected = {c.spec.name: len(c.spec.seeds) for c in cells}
    md = budget_markdown(t.reset_index(), final.reset_index(), "cpu_time_s", expected)
    assert "35 CPU-s" in md
    rows = {line.split("|")[1].strip(): line for line in md.splitlines()[2:]}
    assert "0.25 ± 0.25" in rows["highway / TaEc-RL"]
    assert rows["highway / SAC-constant"].count("not recorded") == 2
    assert "2.0 CPU-min" in final_markdown(final.reset_index())  # 90 and 150 s: 2 min mean
