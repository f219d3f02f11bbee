"""params.yaml validation: every class of error stops with one line and exit code 2."""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest

from taec.layout import DataLayout
from taec.params import ParamsError, load_params
from tests.helpers import REPO, run_stage, tiny_dict, write_params


def _error(tmp_path: Path, data: dict) -> str:
    path = write_params(tmp_path / "params.yaml", data)
    with pytest.raises(ParamsError) as e:
        load_params(path)
    msg = str(e.value)
    assert "\n" not in msg
    return msg


def test_repo_params_are_valid() -> None:
    p = load_params(REPO / "params.yaml")
    assert p.library.horizons == [1, 10, 20]
    assert p.raw_steps == 40


def test_unknown_top_level_key_names_key_and_accepted(tmp_path: Path) -> None:
    d = tiny_dict()
    d["lattise"] = {}
    msg = _error(tmp_path, d)
    assert "unknown key 'lattise'" in msg
    assert "lattice" in msg and "speed_profile" in msg


def test_unknown_nested_key(tmp_path: Path) -> None:
    d = tiny_dict()
    d["lattice"]["lateral_m"]["step"] = 2
    msg = _error(tmp_path, d)
    assert "lattice.lateral_m.step" in msg
    assert "min, max, count" in msg


def test_wrong_type(tmp_path: Path) -> None:
    d = tiny_dict()
    d["lattice"]["lateral_m"]["count"] = "nine"
    msg = _error(tmp_path, d)
    assert "lattice.lateral_m.count" in msg and "integer" in msg


def test_float_given_for_int_is_rejected(tmp_path: Path) -> None:
    d = tiny_dict()
    d["library"]["horizons"] = [1, 10.5, 20]
    msg = _error(tmp_path, d)
    assert "library.horizons[1]" in msg


def test_non_positive_horizon(tmp_path: Path) -> None:
    d = tiny_dict()
    d["library"]["horizons"] = [0, 10]
    msg = _error(tmp_path, d)
    assert "library.horizons" in msg and "1 or even" in msg


def test_odd_horizon(tmp_path: Path) -> None:
    d = tiny_dict()
    d["library"]["horizons"] = [1, 9]
    msg = _error(tmp_path, d)
    assert "library.horizons[1]" in msg and "got 9" in msg and "stride T/2" in msg


def test_horizon_longer_than_raw_trajectory(tmp_path: Path) -> None:
    d = tiny_dict()
    d["library"]["horizons"] = [40]  # raw trajectories have 20 steps here
    msg = _error(tmp_path, d)
    assert "library.horizons" in msg and "20 steps" in msg


def test_settle_time_beyond_the_horizon(tmp_path: Path) -> None:
    d = tiny_dict()
    d["speed_profile"]["settle_times_s"] = [1.0, 3.0]  # horizon_s is 2.0 here
    msg = _error(tmp_path, d)
    assert "speed_profile.settle_times_s" in msg and "(0, speed_profile.horizon_s = 2.0]" in msg


@pytest.mark.parametrize("accel", [0.0, 6.0, -7.5])
def test_ramp_acceleration_zero_or_beyond_the_vehicle(tmp_path: Path, accel: float) -> None:
    d = tiny_dict()
    d["speed_profile"]["ramp_accels_mps2"] = [-2.0, accel]
    msg = _error(tmp_path, d)
    assert "speed_profile.ramp_accels_mps2" in msg and "non-zero and within ±" in msg


@pytest.mark.parametrize("delay", [-0.5, 2.0, 3.0])
def test_ramp_delay_outside_the_horizon(tmp_path: Path, delay: float) -> None:
    d = tiny_dict()
    d["speed_profile"]["ramp_delays_s"] = [0.0, delay]  # horizon_s is 2.0 here
    msg = _error(tmp_path, d)
    assert "speed_profile.ramp_delays_s" in msg and "[0, speed_profile.horizon_s = 2.0)" in msg


def test_unknown_past_path_end_rule_names_the_accepted_ones(tmp_path: Path) -> None:
    d = tiny_dict()
    d["speed_profile"]["past_path_end"] = "extrapolate"
    msg = _error(tmp_path, d)
    assert "speed_profile.past_path_end" in msg
    assert "'drop'" in msg and "'continue_straight'" in msg


def test_a_storage_that_is_not_a_uri(tmp_path: Path) -> None:
    d = tiny_dict()
    d["train"]["storage"] = "/shared/taec"
    msg = _error(tmp_path, d)
    assert "train.storage" in msg and "file:///shared/taec" in msg and "null" in msg


def test_min_greater_than_max(tmp_path: Path) -> None:
    d = tiny_dict()
    d["lattice"]["heading_deg"] = {"min": 30.0, "max": -30.0, "count": 3}
    msg = _error(tmp_path, d)
    assert "lattice.heading_deg" in msg and "must be <= max" in msg


def test_bound_violation(tmp_path: Path) -> None:
    d = tiny_dict()
    d["library"]["bins"]["y_m"] = -0.1
    msg = _error(tmp_path, d)
    assert "library.bins.y_m" in msg and "greater than 0" in msg


def test_cross_section_violation(tmp_path: Path) -> None:
    d = tiny_dict()
    d["speed_profile"]["v0_mps"]["max"] = 30.0  # above vehicle.speed_max_mps
    msg = _error(tmp_path, d)
    assert "speed_profile.v0_mps" in msg and "15.0" in msg


def test_end_nodes_behind(tmp_path: Path) -> None:
    d = tiny_dict()
    d["lattice"]["longitudinal_m"]["min"] = 0.0
    msg = _error(tmp_path, d)
    assert "lattice.longitudinal_m.min" in msg


def test_missing_section(tmp_path: Path) -> None:
    d = tiny_dict()
    del d["library"]
    assert "missing key 'library'" in _error(tmp_path, d)


def test_not_yaml(tmp_path: Path) -> None:
    path = tmp_path / "params.yaml"
    path.write_text("lattice: [unclosed\n")
    with pytest.raises(ParamsError, match="not valid YAML"):
        load_params(path)


def _digest(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


@pytest.mark.parametrize("stage", ["generate", "library"])
def test_stage_exits_2_with_one_line_and_touches_nothing(tmp_path: Path, stage: str) -> None:
    out = DataLayout(tmp_path / "data").raw  # generate's output; library@1 would read it
    out.mkdir(parents=True)
    (out / "precious.parquet").write_bytes(b"earlier results")
    d = tiny_dict()
    d["library"]["horizons"] = [1, 7]
    params = write_params(tmp_path / "params.yaml", d)
    before = _digest(tmp_path)
    args = [f"stages/{stage}.py", "--params", str(params), "--data", str(tmp_path / "data")]
    if stage == "library":
        args += ["--horizon", "1"]
    r = run_stage(*args)
    assert r.returncode == 2, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, r.stderr
    assert "library.horizons[1]" in lines[0] and "got 7" in lines[0]
    assert _digest(tmp_path) == before


def test_cli_validates(tmp_path: Path) -> None:
    d = tiny_dict()
    d["vehicle"]["speed_max_mps"] = "fast"
    params = write_params(tmp_path / "params.yaml", d)
    r = run_stage("-m", "taec.params", str(params))
    assert r.returncode == 2
    assert "vehicle.speed_max_mps" in r.stderr
    ok = run_stage("-m", "taec.params", str(REPO / "params.yaml"))
    assert ok.returncode == 0 and "ok" in ok.stdout


@pytest.mark.parametrize(
    ("section", "edit", "expect"),
    [
        ("train", {"executor": "dask"}, ["train.executor", "'ray'", "'sequential'"]),
        ("train", {"cpus_per_run": 0}, ["train.cpus_per_run", "greater than or equal to 1"]),
        ("ablation", {"horizons": [10, 30]}, ["ablation.horizons", "[30]", "library.horizons"]),
        ("ablation", {"latent_dims": [10]}, ["ablation.latent_dims", "vae.latent_dims"]),
        ("methods", {"encoder": "resnet"}, ["methods.encoder", "'lean'", "'nature'"]),
        ("methods", {"overrides": {"dqn": {}}}, ["methods.overrides.dqn", "sac_constant"]),
        (
            "methods",
            {"overrides": {"sac": {"n_epochs": 3}}},
            ["methods.overrides.sac.n_epochs", "tau"],
        ),
        (
            "methods",
            {"overrides": {"ppo": {"gamma": 2.0}}},
            ["methods.overrides.ppo.gamma", "less"],
        ),
        (
            "methods",
            {"overrides": {"taec": {}}},
            ["methods.overrides", "no entry for sac_constant", "one mapping per method"],
        ),
        ("methods", {"sac": {"ent_coef": -0.1}}, ["methods.sac.ent_coef", "> 0, or auto"]),
        ("methods", {"sac": {"ent_coef": "tuned"}}, ["methods.sac.ent_coef"]),
        ("methods", {"sac": {"gamma_step": 1.5}}, ["methods.sac.gamma_step", "less"]),
        ("methods", {"sac": {"train_freq": 0}}, ["methods.sac.train_freq", "greater"]),
        ("methods", {"sac": {"gradient_steps": 0}}, ["methods.sac.gradient_steps", "greater"]),
        ("methods", {"sac": {"encoder_loss": "both"}}, ["methods.sac.encoder_loss", "'critic'"]),
        ("train", {"n_envs": 0}, ["train.n_envs", "greater than or equal to 1"]),
        ("report", {"iteration_budgets": [5000, 2500]}, ["report.iteration_budgets", "increasing"]),
        ("report", {"wall_time_budgets_s": [0]}, ["report.wall_time_budgets_s", "positive"]),
        ("report", {"env_step_budgets": [100, 100]}, ["report.env_step_budgets", "increasing"]),
        ("report", {"success_thresholds": [1.5]}, ["report.success_thresholds", "(0, 1]"]),
        ("report", {"final_window": 0}, ["report.final_window", "greater than or equal to 1"]),
        ("report", {"budgets": [1]}, ["report.budgets", "iteration_budgets"]),
        ("recording", {"formats": ["avi"]}, ["recording.formats", "'mcap'", "'rrd'"]),
        ("recording", {"formats": []}, ["recording.formats", "at least 1"]),
        ("recording", {"train_every_episodes": -1}, ["recording.train_every_episodes"]),
        ("recording", {"scene_radius_m": 0}, ["recording.scene_radius_m", "greater than 0"]),
        ("recording", {"bev_stride": 2}, ["recording.bev_stride", "bev_every_steps"]),
    ],
)
def test_rl_sections_reject_bad_values(
    tmp_path: Path, section: str, edit: dict, expect: list[str]
) -> None:
    d = tiny_dict()
    d.setdefault(section, {}).update(edit)
    msg = _error(tmp_path, d)
    for word in expect:
        assert word in msg, msg


def test_method_overrides_apply_to_one_method_only(tmp_path: Path) -> None:
    d = tiny_dict()
    d["methods"]["overrides"] = {"taec": {}, "sac_constant": {"gamma": 0.9}, "ppo": {"n_epochs": 3}}
    p = load_params(write_params(tmp_path / "params.yaml", d))
    assert p.methods.sac_for("sac_constant").decision_gamma(10) == 0.9
    assert p.methods.sac_for("taec").gamma is None and p.methods.sac.gamma_step == 0.99
    assert p.methods.sac_for("taec").decision_gamma(10) == pytest.approx(0.99**10)
    assert p.methods.ppo_for().n_epochs == 3 and p.methods.ppo.n_epochs == 2


def test_protocol_params_accept_the_authors_values(tmp_path: Path) -> None:
    d = tiny_dict()
    d["methods"]["sac"].update(ent_coef=1, train_freq=250, gradient_steps=100)  # YAML int
    d["train"]["n_envs"] = 20
    p = load_params(write_params(tmp_path / "params.yaml", d))
    assert p.methods.sac.ent_coef == 1.0 and isinstance(p.methods.sac.ent_coef, float)
    assert p.methods.sac.updates_per_decision(p.train.n_envs) == pytest.approx(1 / 50)
    d["methods"]["sac"]["ent_coef"] = "auto"
    assert load_params(write_params(tmp_path / "p2.yaml", d)).methods.sac.ent_coef == "auto"


# --- issue 17: defects that got through before (each test failed before its fix) ---


@pytest.mark.parametrize("section", ["train", "ablation"])
def test_repeated_seeds_are_refused(tmp_path: Path, section: str) -> None:
    # Before: `train.seeds: [0, 0]` validated, trained both runs, then crashed on mkdir.
    d = tiny_dict()
    d[section]["seeds"] = [0, 1, 0]
    msg = _error(tmp_path, d)
    assert f"key '{section}.seeds[2]': must not repeat a seed (0 appears twice)" in msg


@pytest.mark.parametrize("key", ["horizons", "latent_dims"])
def test_repeated_ablation_cells_are_refused(tmp_path: Path, key: str) -> None:
    d = tiny_dict()
    d["ablation"][key] = [d["ablation"][key][0]] * 2
    assert f"key 'ablation.{key}[1]': must not repeat" in _error(tmp_path, d)


def test_a_key_written_twice_is_refused_with_both_lines(tmp_path: Path) -> None:
    # Before: YAML kept the last value silently.
    path = write_params(tmp_path / "params.yaml", tiny_dict())
    path.write_text(path.read_text() + "seed: 7\n")
    with pytest.raises(ParamsError) as e:
        load_params(path)
    msg = str(e.value)
    assert "key 'seed' appears twice in one mapping (lines" in msg and "\n" not in msg
    first = next(
        i for i, ln in enumerate(path.read_text().splitlines(), 1) if ln.startswith("seed:")
    )
    assert f"lines {first} and {len(path.read_text().splitlines())})" in msg


@pytest.mark.parametrize(
    "section, key", [("vehicle", "speed_max_mps"), ("bev", "m_per_px"), ("reward", "success")]
)
@pytest.mark.parametrize("value", [float("inf"), float("-inf"), float("nan")])
def test_non_finite_numbers_are_refused(
    tmp_path: Path, section: str, key: str, value: float
) -> None:
    d = tiny_dict()
    d.setdefault(section, {})[key] = value
    msg = _error(tmp_path, d)
    assert f"key '{section}.{key}'" in msg and "finite number" in msg


@pytest.mark.parametrize("key", ["eval_every", "checkpoint_every"])
def test_train_schedules_beyond_the_budget_are_refused(tmp_path: Path, key: str) -> None:
    d = tiny_dict()
    d["train"][key] = d["train"]["iterations"] + 1
    assert f"key 'train.{key}': {d['train']['iterations'] + 1} exceeds train.iterations" in (
        _error(tmp_path, d)
    )


def test_ablation_shorter_than_one_evaluation_is_refused(tmp_path: Path) -> None:
    d = tiny_dict()
    d["ablation"]["iterations"] = d["train"]["eval_every"] - 1
    assert "key 'ablation.iterations'" in _error(tmp_path, d)


def test_unreadable_params_files_give_one_line(tmp_path: Path) -> None:
    binary = tmp_path / "params.yaml"
    binary.write_bytes(bytes(range(256)) * 4)
    for path, expect in ((binary, "not a text file"), (tmp_path, "is a directory")):
        with pytest.raises(ParamsError, match=expect) as e:
            load_params(path)
        assert "\n" not in str(e.value)
    proc = run_stage("stages/generate.py", "--params", str(tmp_path), "--data", str(tmp_path / "o"))
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.strip().count("\n") == 0 and "is a directory" in proc.stderr
    assert not (tmp_path / "o").exists()


def test_a_late_lr_decay_must_end_after_it_starts(tmp_path: Path) -> None:
    d = tiny_dict()
    d["methods"]["sac"] |= {"lr_final": 3e-5, "lr_decay_start": 5000, "lr_decay_end": 5000}
    msg = _error(tmp_path, d)
    assert "key 'methods.sac.lr_decay_end'" in msg and "> lr_decay_start (5000)" in msg
    d["methods"]["sac"]["lr_final"] = None  # no decay: the window is not read
    p = load_params(write_params(tmp_path / "params.yaml", d))
    assert p.methods.sac.lr_decay() is None
    d["methods"]["sac"] |= {"lr_final": 3e-5, "lr_decay_start": 5000, "lr_decay_end": 10_000}
    p = load_params(write_params(tmp_path / "params.yaml", d))
    assert p.methods.sac.lr_decay() == (5000, 10_000, 3e-5)
    assert p.methods.sac_for("taec").lr_decay() == (5000, 10_000, 3e-5)  # every SAC method


def test_a_squashed_latent_refuses_a_box_beyond_it(tmp_path: Path) -> None:
    d = tiny_dict()
    d["vae"]["latent_squash"] = "tanh"
    d["methods"]["latent_box"] = 1.5
    msg = _error(tmp_path, d)
    assert "key 'methods.latent_box'" in msg and "(0, 1]" in msg and "tanh" in msg
    d["methods"]["latent_box"] = 1.0
    assert load_params(write_params(tmp_path / "ok.yaml", d)).vae.latent_squash == "tanh"
    d["vae"]["latent_squash"] = "sigmoid"
    msg = _error(tmp_path, d)
    assert "vae.latent_squash" in msg and "'none'" in msg and "'tanh'" in msg
