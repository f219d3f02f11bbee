"""The campaign driver (docs/measured/campaign-10k/campaign.py): its params and its order."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest
import yaml

from taec.params import Params
from tests.helpers import REPO, load_script


def _campaign():  # type: ignore[no-untyped-def]
    return load_script("docs/measured/campaign-10k/campaign.py", "campaign")


def test_campaign_params_are_valid_and_say_the_protocol() -> None:
    c = _campaign()
    p = Params.model_validate(c.campaign_params())
    assert p.train.iterations == p.ablation.iterations == 10_000
    assert p.methods.sac.updates_per_decision(p.train.n_envs) == 1.0
    assert p.vehicle.speed_max_mps == 10.0 and p.speed_profile.v0_mps.max == 10.0
    assert 0 < p.recording.train_every_episodes
    flags = c.flags()
    for key in c.OVERRIDES:
        assert f"-S '{key}=" in flags


def test_campaign_order_puts_no_baseline_last(tmp_path: Path) -> None:
    c = _campaign()
    p = c.campaign_params()
    jobs = c.jobs(p)
    cells = len(p["scenarios"]["names"]) * len(p["methods"]["names"])
    assert len(jobs) == cells * 3 + 3 * len(p["ablation"]["horizons"]) * 4
    first = jobs[:cells]  # seed 0 of every train cell comes first
    assert {j.seed for j in first} == {0} and {j.method for j in first} == set(
        p["methods"]["names"]
    )
    assert all(j.kind == "ablation" for j in jobs[cells * 3 :])
    assert len({j.name for j in jobs}) == len(jobs)
    done = tmp_path / jobs[0].run_rel
    done.mkdir(parents=True)
    (done / "curve.csv").write_text("iteration\n0\n")
    assert c._done(jobs[0], tmp_path) and not c._done(jobs[1], tmp_path)


def test_campaign_refuses_to_mix_params(tmp_path: Path) -> None:
    c = _campaign()
    p = c.campaign_params()
    recorded = tmp_path / "params.yaml"
    c._write_params(p, recorded)
    c._same_params_as_before(p, recorded)  # the same: fine
    q = c.campaign_params()
    q["vehicle"]["speed_max_mps"] = 15.0
    with pytest.raises(SystemExit, match="vehicle.speed_max_mps"):
        c._same_params_as_before(q, recorded)


def test_a_protocol_file_beside_the_results_changes_params_and_estimates(tmp_path: Path) -> None:
    c = _campaign()
    base = c.campaign_params(tmp_path)  # no protocol.yaml: the campaign-10k protocol
    assert base["methods"]["sac"]["train_freq"] == 1
    (tmp_path / "protocol.yaml").write_text(
        "overrides: {methods.sac.train_freq: 4}\nminutes: {taec: 99.0, highway/taec: 150}\n"
    )
    p = Params.model_validate(c.campaign_params(tmp_path))
    assert p.methods.sac.train_freq == 4 and p.train.iterations == 10_000
    taec = [j for j in c.jobs(c.campaign_params(tmp_path)) if j.method == "taec"]
    by_scenario = {j.scenario: c._minutes(j, tmp_path) for j in taec if j.kind == "train"}
    assert by_scenario == {"highway": 150.0, "roundabout": 99.0, "intersection": 99.0}
    t10 = next(j for j in taec if j.kind == "ablation" and j.horizon == 10)  # on the highway
    assert c._minutes(t10, tmp_path) == pytest.approx(150.0 / c.MINUTES["taec"] * 37.0)
    assert "-S 'methods.sac.train_freq=4'" in c.flags(tmp_path)


def test_the_train_freq_8_campaign_protocol() -> None:
    c = _campaign()
    p = Params.model_validate(c.campaign_params(REPO / "docs/measured/campaign-f8"))
    assert p.methods.sac.updates_per_decision(p.train.n_envs) == 1 / 8
    assert p.train.iterations == 10_000 and p.vehicle.speed_max_mps == 10.0


def test_stage_threads_wait_passively_unless_the_caller_says_otherwise(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # a 2-thread VAE build beside busy runs spun at OpenMP barriers (4 s an epoch -> minutes)
    c = _campaign()
    monkeypatch.delenv("OMP_WAIT_POLICY", raising=False)
    assert c._stage_env()["OMP_WAIT_POLICY"] == "PASSIVE"
    monkeypatch.setenv("OMP_WAIT_POLICY", "ACTIVE")
    assert c._stage_env()["OMP_WAIT_POLICY"] == "ACTIVE"


def test_stages_import_the_campaigns_own_checkout(tmp_path: Path) -> None:
    # `python stages/x.py` does not put the checkout on sys.path: a worktree borrowing
    # another checkout's venv imported that checkout's taec until PYTHONPATH said which
    c = _campaign()
    assert c._stage_env()["PYTHONPATH"] == str(c.REPO)
    log = tmp_path / "log"
    script = tmp_path / "stages" / "where.py"  # run from a folder like stages/
    script.parent.mkdir()
    script.write_text("import taec, pathlib; print(pathlib.Path(taec.__file__).parent)\n")
    c._stage([str(script)], log)
    assert log.read_text().strip() == str(c.REPO / "taec")


def test_the_c3_protocol_trains_the_encoder_with_the_critic() -> None:
    c = _campaign()
    p = Params.model_validate(c.campaign_params(REPO / "docs/measured/campaign-c3"))
    assert p.methods.sac.encoder_loss == "critic"
    assert p.methods.sac.updates_per_decision(p.train.n_envs) == 1.0
    assert p.speed_profile.past_path_end == "continue_straight"  # params.yaml's space
    assert p.methods.latent_box == 2.0  # what its runs used, whatever params.yaml says now


def test_each_campaigns_params_are_still_what_its_runs_used() -> None:
    # `campaign.py report` (and `run`) rebuild a campaign's params from today's params.yaml
    # and its protocol.yaml; a default changed since must be pinned in protocol.yaml
    c = _campaign()
    for name in ("campaign-c3", "campaign-c4"):
        results = REPO / "docs/measured" / name
        recorded = yaml.safe_load((results / "params.yaml").read_text())
        assert c._differences(recorded, c.campaign_params(results)) == [], name


def test_every_flag_read_as_yaml_gives_the_campaign_params_back(tmp_path: Path) -> None:
    c = _campaign()
    (tmp_path / "protocol.yaml").write_text(
        "overrides: {speed_profile.ramp_delays_s: null, speed_profile.past_path_end: drop}\n"
    )
    p = c.campaign_params(tmp_path)
    assert p["speed_profile"]["ramp_delays_s"] is None
    flags = re.findall(r"-S '([^']*)'", c.flags(tmp_path))
    assert len(flags) == len(c.OVERRIDES) + 2
    for flag in flags:  # as DVC reads a -S value: YAML (null, not the string "None")
        key, value = flag.split("=", 1)
        node = p
        for part in key.split("."):
            node = node[part]
        assert yaml.safe_load(value) == node, key


def test_partial_keeps_the_latest_curve_of_each_run_in_flight(tmp_path: Path) -> None:
    import csv
    import json

    c = _campaign()
    root, results = tmp_path / "root", tmp_path / "results"
    first, second, third = c.jobs(c.campaign_params(results))[:3]
    rows = [{"iteration": i, "success_rate": i / 2000} for i in (0, 1000, 2000)]
    for job, curve in ((first, rows), (second, rows[:2]), (third, rows)):
        state = root / f"seed{job.seed}" / job.checkpoint_rel / "state.json"
        state.parent.mkdir(parents=True)
        state.write_text(json.dumps({"iterations": 1, "curve": curve}))
    out = results / "partial"
    out.mkdir(parents=True)
    (out / f"{first.stem}_curve_to1000.csv").write_text("stale\n")  # an earlier export
    (out / f"{third.stem}_curve_to1000.csv").write_text("stale\n")
    (results / third.run_rel).mkdir(parents=True)
    (results / third.run_rel / "curve.csv").write_text("iteration\n0\n")  # it has finished

    written = c.partial(root, results)

    assert sorted(p.name for p in out.iterdir()) == sorted(
        [f"{first.stem}_curve_to2000.csv", f"{second.stem}_curve_to1000.csv"]
    )
    assert written == [
        out / f"{first.stem}_curve_to2000.csv",
        out / f"{second.stem}_curve_to1000.csv",
    ]
    with (out / f"{first.stem}_curve_to2000.csv").open() as fh:
        got = list(csv.DictReader(fh))
    assert [(int(r["iteration"]), float(r["success_rate"])) for r in got] == [
        (0, 0.0),
        (1000, 0.5),
        (2000, 1.0),
    ]
    assert first.stem == "highway_taec_seed0"


def _finished(results: Path, job, ledger: list[dict]) -> None:  # type: ignore[no-untyped-def]
    d = results / job.run_rel
    d.mkdir(parents=True)
    for name in ("curve.csv", "metrics.json", "timing.json"):
        (d / name).write_text(f"{job.name} {name}\n")
    ledger.append({"job": job.name, "commit": "abc1234", "start": "s", "wall_s": 9, "workers": 2})


def test_adopt_takes_only_runs_this_campaign_would_compute_the_same(tmp_path: Path) -> None:
    c = _campaign()
    ours, box, other = (tmp_path / n for n in ("ours", "box", "other"))
    p = c.campaign_params()
    c._write_params(p, ours / "params.yaml")
    q = c.campaign_params()
    q["methods"]["latent_box"] = 2 * p["methods"]["latent_box"]  # read by the skill methods
    c._write_params(q, box / "params.yaml")
    r = c.campaign_params()
    r["reward"]["crash"] = -1.0 + r["reward"]["crash"]  # read by every method
    c._write_params(r, other / "params.yaml")
    highway = [j for j in c.jobs(p) if j.scenario == "highway" and j.seed == 0]
    for source in (box, other):
        ledger: list[dict] = []
        for job in highway:
            _finished(source, job, ledger)
        for row in ledger:
            c._append(source / "jobs.csv", row)
    assert c.adopt(ours, other) == []
    taken = c.adopt(ours, box)
    assert {j.method for j in taken} == {"sac", "sac_constant", "ppo"}
    for job in taken:
        assert (ours / job.run_rel / "curve.csv").read_text() == f"{job.name} curve.csv\n"
    assert not (ours / highway[0].run_rel).exists()  # TaEc-RL: its VAE is not in git
    rows = c._rows(ours / "adopted.csv")
    assert [(x["job"], x["source"], x["commit"]) for x in rows] == [
        (j.name, "box", "abc1234") for j in taken
    ]
    assert c.adopt(ours, box) == []  # what it has, it keeps


def test_a_claimed_job_is_skipped_and_a_dead_runners_claim_ends_with_it(tmp_path: Path) -> None:
    import subprocess

    c = _campaign()
    job = c.jobs(c.campaign_params())[0]
    with c._claim(job, tmp_path) as first:
        with c._claim(job, tmp_path) as second:
            assert first and not second
    lock = tmp_path / "claims" / f"{job.stem}.lock"
    holder = subprocess.Popen(  # another runner, killed while it holds the claim
        [
            sys.executable,
            "-c",
            f"import fcntl, time; f = open({str(lock)!r}, 'w'); fcntl.flock(f, fcntl.LOCK_EX);"
            " print('held', flush=True); time.sleep(60)",
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert holder.stdout is not None and holder.stdout.readline().strip() == "held"
    with c._claim(job, tmp_path) as mine:
        assert not mine
    holder.kill()
    holder.wait()
    with c._claim(job, tmp_path) as mine:
        assert mine


def test_run_skips_jobs_another_runner_holds_or_has_finished(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    c = _campaign()
    root, results = tmp_path / "root", tmp_path / "results"
    a, b, d = c.jobs(c.campaign_params(results))[:3]
    ran: list[str] = []

    def fake_run(job, p, root_, results_):  # type: ignore[no-untyped-def]
        ran.append(job.name)
        if job == a:  # meanwhile, another runner finishes b
            (results / b.run_rel).mkdir(parents=True)
            (results / b.run_rel / "curve.csv").write_text("iteration\n0\n")
        return 1.0

    monkeypatch.setattr(c, "_run_job", fake_run)
    monkeypatch.setattr(c, "_prerequisites", lambda *args: None)
    monkeypatch.setattr(c, "_commit", lambda: "abc1234")
    with c._claim(d, root) as held:  # another runner is on d
        assert held
        c.run(
            root,
            results,
            workers=1,
            until=None,
            limit=None,
            scenarios=False,
            only=[a.name, b.name, d.name],
        )
    assert ran == [a.name]
    assert [r["job"] for r in c._rows(results / "jobs.csv")] == [a.name]


def test_a_finished_runs_ledger_row_does_not_wait_for_another_jobs_build(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import itertools
    import threading
    import time

    c = _campaign()
    root, results = tmp_path / "root", tmp_path / "results"
    a, b = c.jobs(c.campaign_params(results))[:2]
    building, release = threading.Event(), threading.Event()
    calls = itertools.count()

    def slow_second_build(*args):  # type: ignore[no-untyped-def]
        if next(calls) == 1:  # the second job's prerequisites: a long VAE build
            building.set()
            release.wait(10)

    def fake_run(job, p, root_, results_):  # type: ignore[no-untyped-def]
        building.wait(10)  # finishes while the other job's build holds the build lock
        return 1.0

    monkeypatch.setattr(c, "_run_job", fake_run)
    monkeypatch.setattr(c, "_prerequisites", slow_second_build)
    monkeypatch.setattr(c, "_commit", lambda: "abc1234")
    runner = threading.Thread(
        target=c.run,
        args=(root, results, 2, None, None),
        kwargs={"scenarios": False, "only": [a.name, b.name]},
    )
    runner.start()
    ledger = results / "jobs.csv"
    deadline = time.monotonic() + 5
    while not ledger.is_file() and time.monotonic() < deadline:
        time.sleep(0.05)
    written_during_build = ledger.is_file() and not release.is_set()
    release.set()
    runner.join(20)
    assert written_during_build
    assert len(c._rows(ledger)) == 2


def test_a_key_added_since_counts_as_the_same_params_only_at_its_old_behaviour() -> None:
    c = _campaign()
    before = {"methods": {"sac": {"lr": 3e-4}}}
    now = {"methods": {"sac": {"lr": 3e-4, "lr_final": None, "lr_decay_start": 5000}}}
    assert c._differences(before, now) == []
    assert c._differences(now, before) == []
    now["methods"]["sac"]["lr_final"] = 3e-5  # a decay the old runs did not have
    assert c._differences(before, now) == ["methods.sac.lr_final"]
    # any other key, present on one side only, is a difference, null or not
    assert c._differences({"a": 1}, {"a": 1, "b": None}) == ["b"]


def _run_files(d: Path, success: list[float], wall: list[float]) -> None:
    d.mkdir(parents=True, exist_ok=True)
    rows = ["iteration,wall_time_s,success_rate"]
    rows += [f"{1000 * i},{w},{s}" for i, (s, w) in enumerate(zip(success, wall, strict=True))]
    (d / "curve.csv").write_text("\n".join(rows) + "\n")
    (d / "metrics.json").write_text(f'{{"last_success_rate": {success[-1]}}}\n')
    (d / "timing.json").write_text(f'{{"wall_time_s": {wall[-1]}}}\n')


def test_adopt_main_copies_the_train_runs_into_the_main_ablation_cell_after_a_witness(
    tmp_path: Path,
) -> None:
    c = _campaign()
    results = tmp_path / "results"
    p = c.campaign_params(results)
    assert (p["vae"]["main_horizon"], p["vae"]["main_latent_dim"]) == (10, 5)
    by = {j.name: j for j in c.jobs(p)}
    for k in (0, 1, 2):
        _run_files(results / by[f"train/highway/taec/seed{k}"].run_rel, [0.0, 0.5 + k / 10], [0, 9])
        c._append(results / "jobs.csv", {"job": f"train/highway/taec/seed{k}", "commit": "c1"})
    assert c.adopt_main_setting(results) == []  # no seed of T10_z5 computed: no proof yet
    assert not (results / by["ablation/T10_z5/seed1"].run_rel).exists()
    witness = results / by["ablation/T10_z5/seed0"].run_rel
    _run_files(witness, [0.0, 0.6], [0, 7])  # differs from the train run's 0.5
    c._append(results / "jobs.csv", {"job": "ablation/T10_z5/seed0", "commit": "c2"})
    assert c.adopt_main_setting(results) == []
    _run_files(witness, [0.0, 0.5], [0, 7])  # the same run, timed on another machine
    taken = c.adopt_main_setting(results)
    assert [j.name for j in taken] == ["ablation/T10_z5/seed1", "ablation/T10_z5/seed2"]
    for k in (1, 2):
        ablation = results / by[f"ablation/T10_z5/seed{k}"].run_rel
        train = results / by[f"train/highway/taec/seed{k}"].run_rel
        assert (ablation / "curve.csv").read_bytes() == (train / "curve.csv").read_bytes()
    rows = c._rows(results / "adopted.csv")
    assert [(r["job"], r["source"], r["commit"]) for r in rows] == [
        ("ablation/T10_z5/seed1", "train/highway/taec/seed1", "c1"),
        ("ablation/T10_z5/seed2", "train/highway/taec/seed2", "c1"),
    ]
    assert c.adopt_main_setting(results) == []  # what it has, it keeps
    assert not (results / by["ablation/T10_z3/seed1"].run_rel).exists()  # other cells: no


def test_cell_order_finishes_a_cell_before_the_next_and_keeps_first_appearance() -> None:
    c = _campaign()
    todo = [j for j in c.jobs(c.campaign_params()) if j.kind == "ablation"]
    assert [j.name for j in todo[:2]] == ["ablation/T1_z2/seed0", "ablation/T1_z3/seed0"]
    ordered = c.cell_order(todo)
    assert sorted(j.name for j in ordered) == sorted(j.name for j in todo)
    assert [j.name for j in ordered[:4]] == [
        "ablation/T1_z2/seed0",
        "ablation/T1_z2/seed1",
        "ablation/T1_z2/seed2",
        "ablation/T1_z3/seed0",
    ]
    # a cell whose seed 0 is done comes where its first remaining seed stood: after every
    # cell that still has its seed 0, its two seeds together
    rest = [j.name for j in c.cell_order([j for j in todo if j.name != "ablation/T1_z3/seed0"])]
    assert rest[-2:] == ["ablation/T1_z3/seed1", "ablation/T1_z3/seed2"]


def test_until_means_the_next_time_that_clock_time_comes() -> None:
    import datetime as dt

    c = _campaign()
    evening = dt.datetime(2026, 12, 23, 22, 9, 30)
    # a session that starts at 22:09 and ends after midnight stops its runner at 00:35
    # tomorrow, not at today's 00:35, which has passed and would skip every job
    assert c.next_time_of_day("00:35", evening) == dt.datetime(2026, 12, 24, 0, 35)
    assert c.next_time_of_day("23:50", evening) == dt.datetime(2026, 12, 23, 23, 50)
    assert c.next_time_of_day("22:09", evening) == dt.datetime(2026, 12, 24, 22, 9)


def test_compare_sums_each_groups_estimate_and_measured_minutes(tmp_path: Path) -> None:
    import json

    c = _campaign()
    (tmp_path / "protocol.yaml").write_text("minutes: {highway/taec: 20, sac: 10}\n")
    jobs = c.jobs(c.campaign_params(tmp_path))
    taec = [j for j in jobs if j.kind == "train" and j.scenario == "highway" and j.method == "taec"]
    sac = next(j for j in jobs if j.kind == "train" and j.method == "sac")
    t20 = next(j for j in jobs if j.kind == "ablation" and j.horizon == 20)
    for job, wall_s in ((taec[0], 600.0), (taec[1], 1800.0), (sac, 900.0), (t20, 3600.0)):
        d = tmp_path / job.run_rel
        d.mkdir(parents=True)
        (d / "curve.csv").write_text("iteration\n0\n")
        (d / "timing.json").write_text(json.dumps({"wall_time_s": wall_s}))
    (tmp_path / taec[2].run_rel).mkdir(parents=True)  # unfinished: no curve, not counted
    (tmp_path / taec[2].run_rel / "timing.json").write_text(json.dumps({"wall_time_s": 1e6}))

    rows = {r["group"]: r for r in c.compare(tmp_path)}

    assert rows["highway/taec"]["runs"] == 2
    assert rows["highway/taec"]["estimate_min"] == 40.0
    assert rows["highway/taec"]["measured_min"] == 40.0 and rows["highway/taec"]["ratio"] == 1.0
    assert rows[f"{sac.scenario}/sac"]["ratio"] == pytest.approx(1.5)
    t20_estimate = 20.0 / c.MINUTES["taec"] * c.MINUTES_PER_HORIZON[20]
    assert rows["ablation/T20"]["estimate_min"] == pytest.approx(t20_estimate)
    assert rows["all"]["runs"] == 4
    assert rows["all"]["measured_min"] == pytest.approx(10 + 30 + 15 + 60)


def _finish(results: Path, job, wall_s: float) -> None:  # type: ignore[no-untyped-def]
    import json

    d = results / job.run_rel
    d.mkdir(parents=True, exist_ok=True)
    (d / "curve.csv").write_text("iteration\n0\n")
    (d / "timing.json").write_text(json.dumps({"wall_time_s": wall_s}))


def test_a_groups_measured_mean_replaces_the_estimate_once_one_of_its_runs_ends(
    tmp_path: Path,
) -> None:
    c = _campaign()
    ablation = [j for j in c.jobs(c.campaign_params(tmp_path)) if j.kind == "ablation"]
    t1 = [j for j in ablation if j.horizon == 1]
    t20 = next(j for j in ablation if j.horizon == 20)
    _finish(tmp_path, t1[0], 1500.0)
    _finish(tmp_path, t1[1], 1860.0)

    means = c.measured_means(tmp_path)

    assert means == {"ablation/T1": pytest.approx(28.0)}
    assert c._expected_minutes(t1[2], tmp_path, means) == pytest.approx(28.0)
    assert c._expected_minutes(t20, tmp_path, means) == c._minutes(t20, tmp_path)


def test_until_skips_a_job_its_groups_measured_runs_say_would_end_too_late(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import datetime as dt

    c = _campaign()
    root, results = tmp_path / "root", tmp_path / "results"
    t1 = [j for j in c.jobs(c.campaign_params(results)) if j.kind == "ablation" and j.horizon == 1]
    ran: list[str] = []
    monkeypatch.setattr(c, "_run_job", lambda job, *args: ran.append(job.name) or 1.0)
    monkeypatch.setattr(c, "_prerequisites", lambda *args: None)
    monkeypatch.setattr(c, "_commit", lambda: "abc1234")
    until = f"{dt.datetime.now() + dt.timedelta(minutes=c.MINUTES_PER_HORIZON[1] + 5):%H:%M}"

    c.run(root, results, 1, until, None, scenarios=False, only=[t1[1].name])
    assert ran == [t1[1].name]  # the estimate alone fits: it runs

    _finish(results, t1[0], 3600.0)  # a measured T = 1 run took an hour
    c.run(root, results, 1, until, None, scenarios=False, only=[t1[2].name])
    assert ran == [t1[1].name]


def test_prerequisites_bring_the_main_models_figures_to_the_report(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from taec.layout import DataLayout
    from taec.report.build import stage_figures

    c = _campaign()
    p = c.campaign_params(tmp_path / "results")
    root, results = tmp_path / "root", tmp_path / "results"
    shared = DataLayout(root / "shared")
    main = (p["vae"]["main_horizon"], p["vae"]["main_latent_dim"])
    other = (main[0], next(z for z in p["ablation"]["latent_dims"] if z != main[1]))
    built = [shared.raw_trajectories]
    for t, z in (main, other):  # every stage output exists: nothing is built
        built += [shared.library(t) / "skills.parquet", shared.library(t) / "metrics.json"]
        built += [shared.vae_model(t, z), shared.vae(t, z) / "metrics.json"]
        built += list(stage_figures(shared, t, z))
    for f in built:
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_bytes(f.name.encode())
    monkeypatch.setattr(c, "_stage", lambda *args: pytest.fail("built something"))

    c._prerequisites(p, {other}, root, results)
    assert not list(results.rglob("*.png"))  # not the main model: no figures

    c._prerequisites(p, {main}, root, results)
    for src in stage_figures(shared, *main):
        assert (results / src.relative_to(shared.root)).read_bytes() == src.name.encode()
