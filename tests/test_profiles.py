"""Profiles (taec.profiles): resolving profiles/*.yaml over params.yaml, the `dvc exp run
-S` flags, the CLI, and a profile run as a DVC experiment in a scratch repository."""

from __future__ import annotations

import os
import shlex
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml

from taec.params import Params, load_params
from taec.profiles import (
    ProfileError,
    flags,
    hydra_value,
    load_profile,
    main,
    merge,
    profile_names,
    resolve_profile,
    restore_base,
    run_profile,
)
from tests.helpers import REPO, SMOKE_PROFILE, TINY, leaves, write_params

PARAMS = REPO / "params.yaml"
PROFILES = REPO / "profiles"


def _profile(tmp_path: Path, body: dict[str, Any], name: str = "p") -> Path:
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(body, sort_keys=False))
    return path


def _error(tmp_path: Path, body: dict[str, Any]) -> str:
    with pytest.raises(ProfileError) as e:
        resolve_profile(_profile(tmp_path, body), PARAMS, PROFILES)
    assert "\n" not in str(e.value)
    return str(e.value)


def test_the_three_profiles_are_files() -> None:
    assert {"authors", "quick", "smoke"} <= set(profile_names(PROFILES))


@pytest.mark.parametrize("name", ["authors", "quick", "smoke"])
def test_each_profile_resolves_to_valid_params(name: str, tmp_path: Path) -> None:
    resolved = resolve_profile(name, PARAMS, PROFILES)
    load_params(write_params(tmp_path / "params.yaml", resolved))  # a complete params file


@pytest.mark.parametrize("name", ["authors", "quick", "smoke"])
def test_no_profile_holds_an_empty_mapping(name: str) -> None:
    empty = [k for k, v in leaves(load_profile(PROFILES / f"{name}.yaml")) if v == {}]
    assert not empty, empty


def test_tiny_is_the_resolved_smoke_profile(tmp_path: Path) -> None:
    assert SMOKE_PROFILE == PROFILES / "smoke.yaml"
    assert resolve_profile("smoke", PARAMS, PROFILES) == TINY
    p = load_params(write_params(tmp_path / "params.yaml", TINY))
    assert p.train.iterations == 20 and p.methods.names == ["taec", "sac_constant"]
    assert set(p.methods.overrides) == {"taec", "sac_constant"}  # the other three deleted


def test_the_quick_profile_keeps_every_stage_kind() -> None:
    q = resolve_profile("quick", PARAMS, PROFILES)
    assert q["library"]["horizons"] == [1, 10, 20]
    assert q["ablation"]["horizons"] == [1, 10, 20]
    assert len(q["scenarios"]["names"]) == 3 and len(q["methods"]["names"]) == 5
    assert q["vae"]["main_latent_dim"] in q["ablation"]["latent_dims"]
    evals = q["train"]["iterations"] // q["train"]["eval_every"] + 1
    assert 3 <= evals <= 5
    assert max(q["report"]["iteration_budgets"]) <= q["train"]["iterations"]


def test_the_authors_profile_is_their_update_ratio() -> None:
    a = Params.model_validate(resolve_profile("authors", PARAMS, PROFILES))
    assert a.train.iterations == 100_000 and a.train.n_envs == 20
    assert a.methods.sac.updates_per_decision(a.train.n_envs) == pytest.approx(1 / 50)
    assert load_params(PARAMS).methods.sac.updates_per_decision(1) == 1.0


def test_a_typo_in_a_profile_names_the_key(tmp_path: Path) -> None:
    msg = _error(tmp_path, {"train": {"iteratons": 500}})
    assert "p.yaml: unknown key 'train.iteratons'" in msg and "iterations" in msg
    assert "train.iterations" in _error(tmp_path, {"train": {"iterations": -1}})
    assert "ablation.iterations" in _error(tmp_path, {"ablation": {"iterations": "many"}})


def test_a_key_written_twice_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "twice.yaml"
    path.write_text("train:\n  iterations: 5\n  iterations: 6\n")
    with pytest.raises(ProfileError, match="appears twice"):
        resolve_profile(path, PARAMS, PROFILES)


def test_mappings_merge_and_other_values_replace() -> None:
    base = {"a": {"x": 1, "y": [1, 2]}, "b": {"m": {}, "n": {}}}
    got = merge(base, {"a": {"y": [3]}, "b": {"~n": None, "o": {}}})
    assert got == {"a": {"x": 1, "y": [3]}, "b": {"m": {}, "o": {}}}
    assert base["b"] == {"m": {}, "n": {}}  # unchanged


def test_deletions_and_empty_mappings_are_checked(tmp_path: Path) -> None:
    assert "no 'methods.overrides.nope' to delete" in _error(
        tmp_path, {"methods": {"overrides": {"~nope": None}}}
    )
    assert "holds no value" in _error(tmp_path, {"methods": {"overrides": {"~ppo": 1}}})
    assert "changes nothing" in _error(tmp_path, {"methods": {"overrides": {"ppo": {}}}})
    assert "missing key 'train.iterations'" in _error(tmp_path, {"train": {"~iterations": None}})
    # a method's entry deleted while the method is still run
    assert "methods.overrides" in _error(tmp_path, {"methods": {"overrides": {"~ppo": None}}})


def test_an_unknown_profile_lists_the_profiles() -> None:
    with pytest.raises(ProfileError) as e:
        resolve_profile("quik", PARAMS, PROFILES)
    assert str(e.value) == "unknown profile 'quik'; profiles in " + str(PROFILES) + (
        "/: " + ", ".join(profile_names(PROFILES))
    )


def test_hydra_values() -> None:
    assert hydra_value(None) == "null"
    assert hydra_value(True) == "true"
    assert hydra_value([0, 1]) == "[0,1]"
    assert hydra_value([60.0, 3600.0]) == "[60.0,3600.0]"
    assert hydra_value(["taec", "sac_constant"]) == '["taec","sac_constant"]'
    assert hydra_value("sequential") == "sequential"
    assert hydra_value("null") == '"null"'  # the string, not null
    assert hydra_value("file:///x") == '"file:///x"'
    assert hydra_value(0.0003) == "0.0003"
    with pytest.raises(ProfileError, match="1e-06"):
        hydra_value(1e-6, "vae.lr")


def test_flags_delete_add_and_set(tmp_path: Path) -> None:
    path = _profile(
        tmp_path,
        {
            "train": {"seeds": [0], "storage": None},
            "methods": {
                "names": ["taec", "sac"],
                "overrides": {"~flat_taec": None, "~ppo": None, "~sac_constant": None},
            },
        },
    )
    assert flags(path, PARAMS, PROFILES) == [
        "-S", "train.seeds=[0]", "-S", "train.storage=null",
        "-S", 'methods.names=["taec","sac"]',
        "-S", "~methods.overrides.flat_taec", "-S", "~methods.overrides.ppo",
        "-S", "~methods.overrides.sac_constant",
    ]  # fmt: skip
    added = _profile(tmp_path, {"methods": {"overrides": {"sac": {"gamma": 0.9}}}}, "added")
    assert flags(added, PARAMS, PROFILES) == ["-S", "+methods.overrides.sac.gamma=0.9"]


@pytest.mark.parametrize("name", ["authors", "quick", "smoke"])
def test_dvc_applies_the_flags_to_the_resolved_params(name: str, tmp_path: Path) -> None:
    """The flags through DVC's own `-S` code (Hydra overrides, written back by ruamel) give
    a params.yaml that taec.params loads as the resolved profile."""
    from dvc.utils.hydra import apply_overrides

    target = tmp_path / "params.yaml"
    shutil.copy(PARAMS, target)
    tokens = flags(name, PARAMS, PROFILES)
    apply_overrides(target, tokens[1::2])
    got = load_params(target).model_dump(mode="json")
    want = resolve_profile(name, PARAMS, PROFILES)
    assert [k for k, v in leaves(want) if dict(leaves(got)).get(k) != v] == []
    assert got == want


def test_cli(capsys: pytest.CaptureFixture[str]) -> None:
    args = ["--params", str(PARAMS), "--profiles-dir", str(PROFILES)]
    assert main(["show", "quick", *args]) == 0
    assert yaml.safe_load(capsys.readouterr().out) == resolve_profile("quick", PARAMS, PROFILES)
    assert main(["flags", "quick", *args]) == 0
    assert shlex.split(capsys.readouterr().out) == flags("quick", PARAMS, PROFILES)
    assert main(["check", "smoke", *args]) == 0
    assert capsys.readouterr().out.strip().endswith(": ok")
    assert main(["list", *args]) == 0
    assert capsys.readouterr().out.split() == profile_names(PROFILES)
    assert main(["show", "nope", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: unknown profile 'nope'; profiles in") and "quick" in err
    assert "\n" not in err


# --- A profile run as a DVC experiment, in a scratch repository ----------------------------

_STAGE = """\
import json, pathlib, sys, yaml
p = yaml.safe_load(open("params.yaml"))
name = sys.argv[1]
with open("runs.log", "a") as f:  # outside DVC: counts the runs
    f.write(name + "\\n")
pathlib.Path("out").mkdir(exist_ok=True)
pathlib.Path(f"out/{name}.json").write_text(json.dumps(p["train"]["iterations"]))
"""

_DVC_YAML = """\
stages:
  first:
    cmd: python stage.py first
    deps: [stage.py]
    params: [train.iterations]
    outs: [{out/first.json: {persist: true}}]
  second:
    cmd: python stage.py second
    deps: [stage.py, out/first.json]
    params: [seed]
    outs: [{out/second.json: {persist: true}}]
"""


def _git(root: Path, *args: str) -> None:
    subprocess.run(["git", *args], cwd=root, check=True, capture_output=True)


@pytest.fixture
def scratch(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> tuple[Path, str]:
    """A git + DVC repository: params.yaml, a two-stage pipeline that logs each run to
    runs.log (outside DVC), and two profiles changing a key the first stage reads."""
    root = tmp_path / "repo"
    root.mkdir()
    bindir = Path(sys.executable).parent
    dvc = str(bindir / "dvc")
    monkeypatch.setenv("PATH", f"{bindir}{os.pathsep}{os.environ['PATH']}")  # stages' python
    _git(root, "init", "-q")
    _git(root, "config", "user.email", "t@example.com")
    _git(root, "config", "user.name", "t")
    subprocess.run([dvc, "init", "-q"], cwd=root, check=True)
    (root / ".dvc" / "config").write_text("[core]\n    analytics = false\n")
    shutil.copy(PARAMS, root / "params.yaml")
    (root / "stage.py").write_text(_STAGE)
    (root / "dvc.yaml").write_text(_DVC_YAML)
    (root / "profiles").mkdir()
    (root / "profiles" / "quick.yaml").write_text("train:\n  iterations: 2000  # why\n")
    (root / "profiles" / "other.yaml").write_text("train:\n  iterations: 3000  # why\n")
    (root / ".gitignore").write_text("runs.log\n")
    subprocess.run([dvc, "repro", "-q"], cwd=root, check=True)
    _git(root, "add", "-A")
    _git(root, "commit", "-qm", "base")
    return root, dvc


def _runs(root: Path) -> list[str]:
    lines = (root / "runs.log").read_text().split()
    (root / "runs.log").write_text("")
    return lines


@pytest.mark.slow
def test_a_profile_runs_as_a_named_experiment_and_leaves_params_yaml(
    scratch: tuple[Path, str],
) -> None:
    root, dvc = scratch
    kw = {"params": root / "params.yaml", "profiles_dir": root / "profiles"}
    state = root / ".dvc" / "tmp" / "taec-profile.json"
    committed = (root / "params.yaml").read_text()
    lock = (root / "dvc.lock").read_text()
    _runs(root)

    assert run_profile("quick", **kw, state=state, dvc=dvc) == 0
    assert _runs(root) == ["first", "second"]  # `second` reads first's output
    listed = subprocess.run([dvc, "exp", "list", "--name-only"], cwd=root, capture_output=True,
                            text=True, check=True).stdout.split()  # fmt: skip
    assert listed == ["quick"]
    assert yaml.safe_load((root / "params.yaml").read_text())["train"]["iterations"] == 2000

    # again: the name exists, nothing is recomputed
    assert run_profile("quick", **kw, state=state, dvc=dvc) == 0
    assert _runs(root) == []

    # back to params.yaml: the file, the lock and the outputs as before
    assert restore_base(kw["params"], state, dvc)
    assert (root / "params.yaml").read_text() == committed
    assert (root / "dvc.lock").read_text() == lock
    assert (root / "out" / "first.json").read_text() == str(load_params(PARAMS).train.iterations)
    subprocess.run([dvc, "repro", "-q"], cwd=root, check=True)
    assert _runs(root) == []  # up to date: the outputs came back from the cache
    assert not restore_base(kw["params"], state, dvc)  # nothing to leave

    # the profile again, after params.yaml's run: its lock and outputs come back
    assert run_profile("quick", **kw, state=state, dvc=dvc) == 0
    assert _runs(root) == []
    # another profile from there: quick's state is saved, `other` runs what differs
    assert run_profile("other", **kw, state=state, dvc=dvc) == 0
    assert _runs(root) == ["first", "second"]
    assert restore_base(kw["params"], state, dvc)
    assert (root / "params.yaml").read_text() == committed


@pytest.mark.slow
def test_restore_refuses_a_params_yaml_edited_since_the_profile_ran(
    scratch: tuple[Path, str],
) -> None:
    root, dvc = scratch
    params, state = root / "params.yaml", root / ".dvc" / "tmp" / "taec-profile.json"
    assert run_profile("quick", params, root / "profiles", state, dvc) == 0
    edited = params.read_text().replace("seed: 0", "seed: 3")
    params.write_text(edited)
    with pytest.raises(ProfileError, match="edited since the 'quick' profile ran"):
        restore_base(params, state, dvc)
    assert params.read_text() == edited
