"""End to end: `dvc repro` of every stage on the tiny (smoke) profile in a temporary copy."""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from taec.recording import cli
from tests.helpers import REPO, TINY, smoke_tree, write_params

pytestmark = pytest.mark.slow


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _run(cmd: list[str], cwd: Path, **extra_env: str) -> subprocess.CompletedProcess[str]:
    bindir = str(Path(sys.executable).parent)
    env = dict(os.environ, PATH=bindir + os.pathsep + os.environ["PATH"], PYTHONPATH=str(cwd))
    env.update(extra_env)
    r = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, f"{cmd} failed:\n{r.stdout}\n{r.stderr}"
    return r


@pytest.fixture(scope="module")
def repo(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = smoke_tree(REPO, tmp_path_factory.mktemp("repo"))
    _run([sys.executable, "-m", "dvc", "repro", "--quiet"], root)
    return root


def test_outputs_exist_with_contract_columns(repo: Path) -> None:
    raw = pd.read_parquet(repo / "data/raw/trajectories.parquet")
    assert {"traj_id", "step", "t", "x", "y", "heading", "v"} <= set(raw.columns)
    summary = json.loads((repo / "data/raw/summary.json").read_text())
    assert summary["trajectories"] == raw["traj_id"].nunique() > 0
    for t in TINY["library"]["horizons"]:
        out = repo / f"data/library/T{t}"
        skills = pd.read_parquet(out / "skills.parquet")
        assert {"skill_id", "step", "x", "y", "heading", "v"} <= set(skills.columns)
        assert skills["step"].max() == t
        metrics = json.loads((out / "metrics.json").read_text())
        assert metrics["kept"] == skills["skill_id"].nunique()
        for png in (
            "fig3a_paths.png",
            "fig3b_speed.png",
            "fig3c_occupancy.png",
            "fig_diversity.png",
        ):
            assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        v0s = TINY["diversity"]["v0_mps"]
        lib_div = metrics["diversity"]
        assert [lib_div[f"v0_{v:g}mps"]["v0_mps"] for v in v0s] == v0s
        assert all(0.0 <= lib_div[f"v0_{v:g}mps"]["library_covers_reference"] <= 1 for v in v0s)
        for z in TINY["vae"]["latent_dims"]:
            vae = repo / f"data/vae/T{t}_z{z}"
            m = json.loads((vae / "metrics.json").read_text())
            assert {
                "val_ade_m",
                "val_fde_m",
                "val_heading_err_rad",
                "val_speed_err_mps",
                "val_kl",
            } <= set(m)
            assert m["epochs"] == TINY["vae"]["epochs"]
            curves = pd.read_csv(vae / "curves.csv")
            assert list(curves["epoch"]) == list(range(1, TINY["vae"]["epochs"] + 1))
            # metrics.json reports the last epoch, with errors of a sane size (the smoke
            # profile's 2 epochs are too few to require that the loss falls)
            assert m["val_ade_m"] == pytest.approx(curves["val_ade_m"].iloc[-1])
            assert 0.0 < m["val_ade_m"] < 5.0 and 0.0 < m["val_fde_m"] < 10.0
            dec_div = m["diversity"]
            for v in v0s:
                row = dec_div[f"v0_{v:g}mps"]
                assert row["decoder_samples"] == TINY["diversity"]["decoder_samples"]
                assert 0.0 <= row["decoder_covers_reference"] <= 1.0
            fit = m["box_fit"]
            assert fit["latent_box"] == TINY["methods"]["latent_box"]
            assert 0.0 <= fit["library_in_box"] <= 1.0 and fit["clipped_ade_m"] >= 0.0
            for png in ("fig_reconstructions.png", "fig9_latent.png", "fig_diversity.png"):
                assert (vae / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
            assert not (repo / f"data/checkpoints/vae/T{t}_z{z}.pt").exists()


def test_scenario_stage_outputs(repo: Path) -> None:
    for name in TINY["scenarios"]["names"]:
        out = repo / f"data/scenarios/{name}"
        assert (out / "bev_channels.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        s = json.loads((out / "summary.json").read_text())
        assert s["scenario"] == name and s["scripted_driver"]["episodes"] == 1
        assert 0.0 <= s["scripted_driver"]["road_completion"] <= 1.0
        careful = s["reference_drivers"]["careful"]
        assert careful["episodes"] == 2 and 0.0 <= careful["success_rate"] <= 1.0
        on_eval = s["reference_drivers"]["careful_on_eval_seeds"]  # the learners' episodes
        assert on_eval["episodes"] == TINY["train"]["eval_episodes"]
        assert set(on_eval["failed_seeds"]) <= {"1000000"}
        # the careful driver on a learner's information, on the same seeds
        sighted = s["reference_drivers"]["sighted"]
        assert sighted["episodes"] == 2 and 0.0 <= sighted["success_rate"] <= 1.0
        sighted_eval = s["reference_drivers"]["sighted_on_eval_seeds"]
        assert sighted_eval["episodes"] == TINY["train"]["eval_episodes"]
        previews = pd.read_parquet(out / "recordings/index.parquet")
        assert list(previews["episode_id"]) == ["preview-seed0"]
        assert cli.main(["verify", str(out)]) == 0


def _train_cells() -> list[tuple[Path, Path]]:
    """(run dir, summary dir) of every train and ablation cell of the tiny profile."""
    cells = [
        (Path(f"data/runs/{s}/{m}"), Path(f"data/summary/train/{s}/{m}"))
        for s in TINY["scenarios"]["names"]
        for m in TINY["methods"]["names"]
    ]
    ab = TINY["ablation"]
    cells += [
        (Path(f"data/ablation/T{t}_z{z}"), Path(f"data/summary/ablation/T{t}_z{z}"))
        for t in ab["horizons"]
        for z in ab["latent_dims"]
    ]
    return cells


def test_train_and_ablation_outputs(repo: Path) -> None:
    tr = TINY["train"]
    for run_dir, summary_dir in _train_cells():
        seeds = TINY["ablation"]["seeds"] if "ablation" in str(run_dir) else tr["seeds"]
        for seed in seeds:
            d = repo / run_dir / f"seed{seed}"
            curve = pd.read_csv(d / "curve.csv")
            assert list(curve.columns[:5]) == [
                "iteration",
                "wall_time_s",
                "env_steps",
                "success_rate",
                "road_completion",
            ]
            assert curve["iteration"].iloc[0] == 0 and curve["iteration"].iloc[-1] >= 20
            m = json.loads((d / "metrics.json").read_text())
            assert m["seed"] == seed and m["last_iteration"] == curve["iteration"].iloc[-1]
            assert (d / "model.zip").stat().st_size > 0
            assert json.loads((d / "timing.json").read_text())["iterations"] >= 20
            index = pd.read_parquet(d / "recordings/index.parquet")
            assert (index["kind"] == "eval").sum() == len(curve)  # 1 episode per evaluation
            assert (d / "recordings" / index["rrd"].iloc[0]).stat().st_size > 0
        summary = json.loads((repo / summary_dir / "metrics.json").read_text())
        assert summary["seeds"] == seeds and 0.0 <= summary["last_success_rate_mean"] <= 1.0
        assert "success_rate_std" in pd.read_csv(repo / summary_dir / "curve.csv").columns
        assert (repo / summary_dir / "curve.png").read_bytes()[:4] == b"\x89PNG"
    assert not any((repo / "data/checkpoints").glob("train/*/*/seed*"))


def test_pipeline_is_up_to_date_after_repro(repo: Path) -> None:
    r = _run([sys.executable, "-m", "dvc", "status", "--json"], repo)
    assert json.loads(r.stdout) == {}, r.stdout  # no stage or output has changed


def test_same_params_give_the_same_library_bytes(repo: Path) -> None:
    files = [repo / "data/raw/trajectories.parquet"] + [
        repo / f"data/library/T{t}/skills.parquet" for t in TINY["library"]["horizons"]
    ]
    metrics = [
        repo / f"data/vae/T{t}_z{z}/metrics.json"
        for t in TINY["library"]["horizons"]
        for z in TINY["vae"]["latent_dims"]
    ]
    # Same params and seed give the same RL metrics on CPU (wall time lives elsewhere).
    metrics += [repo / summary / "metrics.json" for _, summary in _train_cells()]
    metrics.append(repo / "data/report/summary.json")
    before = [_sha(f) for f in files + metrics]
    # ... whatever thread count the machine offers: the params pin torch's threads
    # (vae.cpu_threads, train.cpus_per_run), so one thread here must change no byte
    _run(
        [sys.executable, "-m", "dvc", "repro", "--force", "--quiet"],
        repo,
        OMP_NUM_THREADS="1",
        MKL_NUM_THREADS="1",
    )
    assert [_sha(f) for f in files + metrics] == before


def _expected_runs() -> int:
    ab = TINY["ablation"]
    train = (
        len(TINY["scenarios"]["names"])
        * len(TINY["methods"]["names"])
        * len(TINY["train"]["seeds"])
    )
    return train + len(ab["horizons"]) * len(ab["latent_dims"]) * len(ab["seeds"])


def test_aggregate_report(repo: Path) -> None:
    out = repo / "data/report"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runs"] == {"complete": _expected_runs(), "partial": 0, "missing": 0}
    assert sum(summary["claims"].values()) == len(pd.read_csv(out / "tables/claims.csv"))
    report = (out / "REPORT.md").read_text()
    assert "Every expected run is present and complete." in report
    for png in ("fig7_curves", "fig10_ablation", "fig9_latent", "fig3a_paths", "fig3c_occupancy"):
        assert (out / f"figures/{png}.png").read_bytes()[:4] == b"\x89PNG"
        assert f"figures/{png}.png" in report
    for s in TINY["scenarios"]["names"]:
        for m in TINY["methods"]["names"]:
            seed_curve = pd.read_csv(repo / f"data/runs/{s}/{m}/seed0/curve.csv")
            plot = pd.read_csv(out / f"plots/{s}/{m}.csv")
            assert plot["success_rate"].tolist() == pytest.approx(
                seed_curve["success_rate"].round(4).tolist()
            )  # one seed: the mean is that seed
    m = json.loads(_run([sys.executable, "-m", "dvc", "metrics", "show", "--json"], repo).stdout)
    (workspace,) = m.values()  # one revision: the workspace
    shown = workspace["data"]["data/report/summary.json"]["data"]
    assert shown["runs"]["complete"] == _expected_runs()


def test_dvc_plots_render_offline(repo: Path, tmp_path: Path) -> None:
    import vl_convert as vlc

    template = tmp_path / "offline.html"
    _run([sys.executable, "-m", "taec.report.offline", "template", str(template)], repo)
    _run(
        [sys.executable, "-m", "dvc", "plots", "show", "--html-template", str(template),
         "-o", str(tmp_path / "plots")],
        repo,
    )  # fmt: skip
    html = (tmp_path / "plots/index.html").read_text()
    assert "https://cdn" not in html and "window.vegaEmbed=" in html
    s = TINY["scenarios"]["names"][0]
    name = f"fig7_{s}_success_rate_vs_iterations"
    assert f"vegaEmbed('#{name}'" in html
    shown = json.loads(
        _run([sys.executable, "-m", "dvc", "plots", "show", "--json", name], repo).stdout
    )
    spec = shown["data"][name][0]["content"]
    curves = {row["filename"] for row in spec["data"]["values"]}
    assert curves == {f"{m}.csv" for m in TINY["methods"]["names"]}
    # only the paper's other methods, absent from the smoke profile, are reported missing
    assert all(e["type"] == "FileNotFoundError" for e in shown.get("errors", []))
    svg = vlc.vegalite_to_svg(spec, vl_version="5.21")  # the same spec, rendered offline
    assert svg.count("<path") > 5


def test_bad_params_under_dvc_lose_nothing(repo: Path) -> None:
    outs = [repo / "data/raw/trajectories.parquet", repo / "data/library/T10/skills.parquet"]
    before = [_sha(f) for f in outs]
    good = (repo / "params.yaml").read_text()
    bad = dict(TINY, lattice=dict(TINY["lattice"], lateral_m={"min": 1.0, "max": -1.0, "count": 3}))
    write_params(repo / "params.yaml", bad)
    try:
        bindir = str(Path(sys.executable).parent)
        env = dict(os.environ, PATH=bindir + os.pathsep + os.environ["PATH"])
        r = subprocess.run(
            [sys.executable, "-m", "dvc", "repro"],
            cwd=repo,
            env=env,
            capture_output=True,
            text=True,
            timeout=600,
        )
        assert r.returncode != 0
        assert "lattice.lateral_m" in r.stdout + r.stderr
        assert [_sha(f) for f in outs] == before
    finally:
        (repo / "params.yaml").write_text(good)


def test_experiment_diff_workflow(repo: Path) -> None:
    """The README's worked example: one method's override reruns only that method."""
    _run(["git", "add", "-A"], repo)
    _run(["git", "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "base"], repo)
    method = TINY["methods"]["names"][-1]
    r = _run(
        [sys.executable, "-m", "dvc", "exp", "run", "-n", "g09", "-S",
         f"++methods.overrides.{method}.gamma=0.9"],
        repo,
    )  # fmt: skip
    ran = sorted(line.split("'")[1] for line in r.stdout.splitlines() if "Running stage" in line)
    assert ran == sorted(
        [f"train@{s}-{method}" for s in TINY["scenarios"]["names"]] + ["aggregate", "grid"]
    ), r.stdout
    # the grid stage (it tracks every method's params) trains that method's runs only
    trained = sorted(line.split()[1].rstrip(":") for line in r.stdout.splitlines()
                     if line.startswith("done "))  # fmt: skip
    assert trained == sorted(
        f"{s}/{method}/seed{k}" for s in TINY["scenarios"]["names"] for k in TINY["train"]["seeds"]
    ), r.stdout
    dvc = [sys.executable, "-m", "dvc"]
    diff = _run([*dvc, "params", "diff", "HEAD", "g09"], repo).stdout
    assert f"methods.overrides.{method}.gamma" in diff and "0.9" in diff
    # metrics of both revisions are read back (data/ is not in git: from the DVC cache)
    metrics = json.loads(
        _run([*dvc, "metrics", "diff", "HEAD", "g09", "--all", "--json"], repo).stdout
    )
    report = metrics["data/report/summary.json"]
    s = TINY["scenarios"]["names"][0]
    row = report[f"train.{s}.{method}.final_success_mean"]
    assert row["old"] is not None and row["new"] is not None
    shown = json.loads(_run([*dvc, "exp", "show", "--json"], repo).stdout)
    exps = [e for base in shown for e in (base.get("experiments") or [])]
    g09 = next(e for e in exps if e["name"] == "g09")["revs"][0]["data"]
    assert "data/report/summary.json" in g09["metrics"]
    plots = json.loads(_run([*dvc, "plots", "diff", "HEAD", "g09", "--json"], repo).stdout)
    name = f"fig7_{s}_success_rate_vs_iterations"
    revs = {row["rev"] for row in plots["data"][name][0]["content"]["data"]["values"]}
    assert len(revs) == 2, revs  # one curve per method and revision
